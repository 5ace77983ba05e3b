"""The README's commands, `python3 deploy/bootstrap.py run`, `test` and `lint`, without a real install:
what bootstrap would exec or run for each command, when it (re)installs the venv, and its one-line
errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from deploy import bootstrap

FAKE_PYTHON = Path("/venv/bin/python")


@pytest.fixture
def execs(monkeypatch):
    """The argv bootstrap would exec (ensure_venv returns a fake venv python, execv is recorded)."""
    calls: list[tuple[str, list[str]]] = []
    monkeypatch.setattr(bootstrap, "ensure_venv", lambda: FAKE_PYTHON)
    monkeypatch.setattr(bootstrap.os, "execv", lambda path, args: calls.append((path, list(args))))
    monkeypatch.setattr(bootstrap.os, "chdir", lambda path: calls.append(("chdir", [str(path)])))
    return calls


@pytest.mark.parametrize(
    "argv, exec_args",
    [
        (["run"], [str(bootstrap.BIN / "flocksight"), "run"]),
        (
            ["run", "--scenario", "powerline", "--speed", "5"],
            [str(bootstrap.BIN / "flocksight"), "run", "--scenario", "powerline", "--speed", "5"],
        ),
        (["test"], [str(FAKE_PYTHON), "-m", "pytest"]),
        (["test", "-k", "foo"], [str(FAKE_PYTHON), "-m", "pytest", "-k", "foo"]),
    ],
)
def test_run_and_test_exec_the_venv_command_from_the_repository_root(execs, argv, exec_args):
    assert bootstrap.main(argv) == 0
    assert execs == [("chdir", [str(bootstrap.ROOT)]), (exec_args[0], exec_args)]


def test_shell_prints_the_venv_bin_folder_and_execs_nothing(execs, capsys):
    assert bootstrap.main(["shell"]) == 0
    assert capsys.readouterr().out.strip() == str(bootstrap.BIN)
    assert [c for c in execs if c[0] != "chdir"] == []


@pytest.mark.parametrize("argv", [[], ["teleport"], ["--help"]])
def test_no_or_an_unknown_command_prints_the_usage_and_exits_2(monkeypatch, execs, capsys, argv):
    monkeypatch.setattr(bootstrap, "ensure_venv", lambda: pytest.fail("no venv for a usage error"))
    assert bootstrap.main(argv) == 2
    out = capsys.readouterr().out
    assert "python3 deploy/bootstrap.py run" in out and "python3 deploy/bootstrap.py test" in out
    assert "python3 deploy/bootstrap.py lint" in out
    assert execs == []


LINT_RUNS = [
    [str(FAKE_PYTHON), "-m", "ruff", "check", "."],
    [str(FAKE_PYTHON), "-m", "ruff", "format", "--check", "."],
    [str(FAKE_PYTHON), "-m", "mypy"],
]


@pytest.fixture
def lint_runs(monkeypatch, execs):
    """The commands `lint` runs (recorded, from the repository root), each exiting with the code
    that `exit_codes` gives its tool and check (0 unless set)."""
    runs: list[list[str]] = []
    exit_codes: dict[str, int] = {}

    def fake_run(cmd):
        runs.append(list(cmd))
        return subprocess.CompletedProcess(cmd, exit_codes.get(" ".join(cmd[2:]), 0))

    monkeypatch.setattr(bootstrap.subprocess, "run", fake_run)
    return runs, exit_codes


def test_lint_runs_ruff_check_ruff_format_check_and_mypy_in_the_venv_from_the_root(lint_runs, execs, capsys):
    runs, _ = lint_runs
    assert bootstrap.main(["lint"]) == 0
    assert runs == LINT_RUNS
    assert execs == [("chdir", [str(bootstrap.ROOT)])], "lint runs its checks, it execs nothing"
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("failing", ["ruff check .", "ruff format --check .", "mypy"])
def test_any_failed_check_fails_lint_with_one_line_after_running_every_check(lint_runs, capsys, failing):
    runs, exit_codes = lint_runs
    exit_codes[failing] = 1
    assert bootstrap.main(["lint"]) == 1
    assert runs == LINT_RUNS, "the other checks still run, so one lint run shows every problem"
    err = capsys.readouterr().err
    assert err == f"bootstrap: error: lint failed: {failing}\n"


def test_a_failed_install_is_one_line_and_exit_1(monkeypatch, execs, capsys):
    def failing() -> Path:
        raise subprocess.CalledProcessError(1, ["/venv/bin/python", "-m", "pip", "install", "-e", "."])

    monkeypatch.setattr(bootstrap, "ensure_venv", failing)
    assert bootstrap.main(["run"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bootstrap: error: installing failed") and "exited with 1" in err
    assert execs == []


@pytest.fixture
def repo(tmp_path, monkeypatch):
    """A throw-away repository root for ensure_venv: its pyproject.toml and venv paths; pip and
    venv creation are recorded instead of run."""
    root = tmp_path / "repo"
    root.mkdir()
    (root / "pyproject.toml").write_text("[project]\nname = 'flocksight'\n")
    venv_dir = root / ".venv"
    monkeypatch.setattr(bootstrap, "ROOT", root)
    monkeypatch.setattr(bootstrap, "VENV", venv_dir)
    monkeypatch.setattr(bootstrap, "STAMP", venv_dir / ".flocksight-installed")
    monkeypatch.setattr(bootstrap, "BIN", venv_dir / "bin")
    calls: list[list[str]] = []
    monkeypatch.setattr(bootstrap.subprocess, "run", lambda cmd, check: calls.append(list(cmd)))

    class FakeBuilder:
        def __init__(self, **kwargs) -> None:
            calls.append(["venv", *sorted(kwargs)])

        def create(self, path) -> None:
            (Path(path) / "bin").mkdir(parents=True)
            (Path(path) / "bin" / "python").write_text("")

    monkeypatch.setattr(bootstrap.venv, "EnvBuilder", FakeBuilder)
    return root, calls


def test_the_venv_is_created_once_and_reinstalled_only_when_pyproject_changes(repo):
    root, calls = repo
    python = root / ".venv" / "bin" / "python"
    pip_install = [str(python), "-m", "pip", "install", "--quiet", "-e", f"{root}[test]"]

    assert bootstrap.ensure_venv() == python  # first use: create, install, stamp
    assert calls[0] == ["venv", "clear", "with_pip"] and calls[-1] == pip_install and len(calls) == 3
    calls.clear()
    assert bootstrap.ensure_venv() == python  # unchanged: nothing to do
    assert calls == []
    (root / "pyproject.toml").write_text("[project]\nname = 'flocksight'\ndependencies = ['numpy']\n")
    assert bootstrap.ensure_venv() == python  # changed: reinstall into the existing venv
    assert calls[-1] == pip_install and not any(c[0] == "venv" for c in calls)
    calls.clear()
    assert bootstrap.ensure_venv() == python
    assert calls == []


def test_a_failed_install_leaves_no_stamp_so_the_next_run_retries(repo, monkeypatch):
    root, calls = repo

    def pip_fails(cmd, check):
        calls.append(list(cmd))
        raise subprocess.CalledProcessError(1, cmd)

    monkeypatch.setattr(bootstrap.subprocess, "run", pip_fails)
    with pytest.raises(subprocess.CalledProcessError):
        bootstrap.ensure_venv()
    assert not (root / ".venv" / ".flocksight-installed").exists()


def test_a_python_older_than_3_11_gets_one_line(monkeypatch, repo):
    monkeypatch.setattr(sys, "version_info", (3, 10, 12, "final", 0))
    monkeypatch.setattr(sys, "version", "3.10.12 (main, Jun 11 2023) [GCC 11.4.0]")
    monkeypatch.setattr(bootstrap.os, "execv", lambda *_: pytest.fail("nothing is executed"))
    with pytest.raises(SystemExit) as exc:
        bootstrap.main(["run"])
    assert exc.value.code == "bootstrap: error: FlockSight needs Python 3.11 or newer, this is 3.10.12"
    _root, calls = repo
    assert calls == [], "nothing is created or installed"
