#!/usr/bin/env python3
"""Set-up and entry for a fresh clone: needs only Python 3.11+ and pip.

    python3 deploy/bootstrap.py run [flocksight run options]   # the default mission (MBS, 10 POIs)
    python3 deploy/bootstrap.py test [pytest options]          # the whole test suite
    python3 deploy/bootstrap.py lint                           # ruff check, ruff format --check, mypy
    python3 deploy/bootstrap.py shell                          # print the venv's bin folder

Creates `.venv/` in the repository on first use and installs FlockSight into it (editable, with the
test extras); reinstalls when pyproject.toml changes. Standard library only.

`lint` runs every check (configured in pyproject.toml) even after one fails, and exits 1 if any did.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"
STAMP = VENV / ".flocksight-installed"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
# `python -m` each of these in the venv; what they check is configured in pyproject.toml.
LINT_CHECKS = (("ruff", "check", "."), ("ruff", "format", "--check", "."), ("mypy",))


def _wanted_stamp() -> str:
    return hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()


def ensure_venv() -> Path:
    if sys.version_info < (3, 11):
        sys.exit(f"bootstrap: error: FlockSight needs Python 3.11 or newer, this is {sys.version.split()[0]}")
    python = BIN / "python"
    if STAMP.exists() and STAMP.read_text().strip() == _wanted_stamp() and python.exists():
        return python
    if not python.exists():
        print(f"bootstrap: creating {VENV.relative_to(ROOT)}/", flush=True)
        venv.EnvBuilder(with_pip=True, clear=True).create(VENV)
    print("bootstrap: installing FlockSight and its dependencies (first run takes a few minutes)", flush=True)
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "-e", f"{ROOT}[test]"], check=True)
    STAMP.write_text(_wanted_stamp())
    return python


def lint(python: Path) -> int:
    failed = []
    for check in LINT_CHECKS:
        print(f"bootstrap: {' '.join(check)}", flush=True)
        if subprocess.run([str(python), "-m", *check]).returncode != 0:
            failed.append(" ".join(check))
    if failed:
        print(f"bootstrap: error: lint failed: {'; '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("run", "test", "lint", "shell"):
        print(__doc__)
        return 2
    try:
        python = ensure_venv()
    except subprocess.CalledProcessError as exc:
        print(f"bootstrap: error: installing failed ({exc.cmd[3:]} exited with {exc.returncode})", file=sys.stderr)
        return 1
    command, rest = argv[0], argv[1:]
    os.chdir(ROOT)
    if command == "shell":
        print(BIN)
        return 0
    if command == "lint":
        return lint(python)
    if command == "run":
        args = [str(BIN / "flocksight"), "run", *rest]
    else:
        args = [str(python), "-m", "pytest", *rest]
    os.execv(args[0], args)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
