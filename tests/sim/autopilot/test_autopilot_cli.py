"""python -m sim.autopilot: argument errors and clean shutdown."""

import os
import signal
import subprocess
import sys

import pytest

from sim.autopilot.launch import REPO_ROOT, StandaloneAutopilot

from autopilot_rawlink import RawLink

pytestmark = pytest.mark.timeout(60)


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "sim.autopilot", *args], cwd=str(REPO_ROOT), capture_output=True, text=True, timeout=20
    )


@pytest.mark.parametrize(
    "args, names",
    [
        (["--standalone"], "--mavlink-port"),
        (["--standalone", "--mavlink-port", "abc"], "--mavlink-port"),
        (["--standalone", "--mavlink-port", "70000"], "--mavlink-port"),
        (["--standalone", "--mavlink-port", "14540", "--start", "1,2"], "--start"),
        (["--standalone", "--mavlink-port", "14540", "--start", "1,2,-3"], "--start"),
        (["--standalone", "--mavlink-port", "14540", "--speed", "0"], "--speed"),
        (["--standalone", "--mavlink-port", "14540", "--speed", "nan"], "--speed"),
        (["--standalone", "--mavlink-port", "14540", "--sysid", "0"], "--sysid"),
        (["--standalone", "--mavlink-port", "14540", "--model", "blimp"], "--model"),
        (["--standalone", "--mavlink-port", "14540", "--log-level", "LOUD"], "--log-level"),
        (["--standalone", "--mavlink-port", "14540", "--yaw-deg", "inf"], "--yaw-deg"),
        (["--mavlink-port", "14540"], "--standalone"),
        (["--standalone", "--mavlink-listen", "-1"], "--mavlink-listen"),
        (["--standalone", "--mavlink-listen", "x"], "--mavlink-listen"),
        (["--standalone", "--mavlink-port", "14540", "--mavlink-listen", "0"], "--mavlink-listen"),
        (["--standalone", "--mavlink-port", "14540", "--bogus"], "--bogus"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(args, names):
    r = run_cli(*args)
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, r.stderr
    assert names in lines[0]
    assert "Traceback" not in r.stderr
    assert r.stdout == ""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_cleanly_with_exit_0(sig):
    ap = StandaloneAutopilot(model="point_mass").start()  # binds a port and reports it
    link = RawLink.to(ap.port)
    try:
        assert link.heartbeat(5.0) is not None  # it is up and talking
        os.kill(ap.pid, sig)
        ap.proc.wait(10)
        assert ap.proc.returncode == 0
        assert "Traceback" not in ap.stderr_text()
        assert "autopilot stopped" in ap.stderr_text()
    finally:
        link.close()
        ap.stop()


def test_bad_config_file_gives_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "ap.toml"
    bad.write_text("[vehicle]\nmass = 2.0\n")
    r = run_cli("--standalone", "--mavlink-port", "14540", "--config", str(bad))
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "autopilot.vehicle.mass" in lines[0], r.stderr


def test_help_exits_0():
    r = run_cli("--help")
    assert r.returncode == 0 and "--mavlink-port" in r.stdout
