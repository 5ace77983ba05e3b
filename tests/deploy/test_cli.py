"""The CLI refuses bad input with one line naming what was wrong, and a non-zero exit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def flocksight(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "deploy", *args], cwd=ROOT, capture_output=True, text=True, timeout=60)


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "--scenario", "atlantis"], "no bundled scenario 'atlantis'"),
        (["run", "--scenario", "small", "--speed", "-1"], "--speed"),
        (["run", "--scenario", "small", "--speed", "fast"], "--speed"),
        (["run", "--scenario", "small", "--pois", "50"], "no POI set '50'"),
        (["run", "--scenario", "small", "--photographers", "7"], "--photographers"),
        (["run", "--bogus"], "unrecognized arguments: --bogus"),
        (["teleport"], "unknown command 'teleport'"),
        (["gcs", "--run", "bad run", "--scenario", "deploy/scenarios/small.json"], "run"),
        (
            [
                "explorer",
                "--run",
                "r",
                "--id",
                "explorer-1",
                "--mavlink-port",
                "80",
                "--scenario",
                "deploy/scenarios/small.json",
            ],
            "--mavlink-port",
        ),
        (
            [
                "photographer",
                "--run",
                "r",
                "--id",
                "explorer-1",
                "--mavlink-port",
                "14600",
                "--scenario",
                "deploy/scenarios/small.json",
            ],
            "is not a photographer",
        ),
    ],
)
def test_bad_arguments(args, needle):
    assert needle in one_line_error(flocksight(*args))


def test_bad_scenario_file_names_the_field(tmp_path):
    raw = json.loads((ROOT / "deploy" / "scenarios" / "small.json").read_text())
    raw["obstacles"][0]["size_m"] = [12, 0, 12]
    bad = tmp_path / "broken.json"
    bad.write_text(json.dumps(raw))
    line = one_line_error(flocksight("run", "--scenario", str(bad)))
    assert "broken.json" in line and "obstacles[0].size_m" in line


def test_scenarios_lists_the_bundled_ones():
    proc = flocksight("scenarios")
    assert proc.returncode == 0
    assert {line.split()[0] for line in proc.stdout.splitlines()} >= {"mbs", "powerline", "small"}
