"""The launcher's timeouts: a router that never reports its endpoint, an agent that never reports
ready, a mission longer than the wall timeout. Each ends with one line naming what timed out, exit
code 1, and no process of the run left behind (the launcher's own teardown; the fixture checks
again). Children are faked by tests/deploy/launcher_driver.py; the rest (GCS, autopilots, world)
are the real processes."""

from __future__ import annotations

import json
import signal

import pytest

from deploy.cli import resolve_scenario
from deploy.launcher import MissionConfig
from protocol.errors import ConfigError
from tests.deploy.launcher_driver import FAKES_ENV, MISSION_ENV
from tests.multiprocess.conftest import assert_nothing_left, mission, run_processes  # noqa: F401 (fixture)

ERROR = "flocksight run: error: "


def _launch(mission, fakes: dict[str, str], overrides: dict[str, float], *args: str):
    return mission(
        "--scenario",
        "small",
        "--explorers",
        "1",
        "--photographers",
        "1",
        "--quiet",
        *args,
        module="tests.deploy.launcher_driver",
        env={FAKES_ENV: json.dumps(fakes), MISSION_ENV: json.dumps(overrides)},
    )


def _failure(m, timeout_s: float = 90.0) -> str:
    """The launcher's one error line, once it has exited with 1 and ended every process of the run."""
    assert m.wait(timeout_s) == 1, m.stdout + m.stderr
    errors = [line for line in m.stderr_lines if line.startswith(ERROR)]
    assert len(errors) == 1, m.stderr
    assert "Traceback" not in m.stderr + m.stdout
    assert_nothing_left(m.run, within_s=10.0)
    return errors[0].removeprefix(ERROR)


def test_ready_timeouts_default_to_the_old_values_and_must_be_positive():
    cfg = MissionConfig(scenario=resolve_scenario("small"))
    assert (cfg.endpoint_timeout_s, cfg.agents_ready_timeout_s) == (20.0, 300.0)
    for bad in ({"endpoint_timeout_s": 0.0}, {"agents_ready_timeout_s": -1.0}):
        with pytest.raises(ConfigError, match="ready timeouts must be > 0"):
            MissionConfig(scenario=resolve_scenario("small"), **bad)


@pytest.mark.timeout(120)
def test_a_router_that_never_reports_its_endpoint_times_out(mission):
    m = _launch(mission, {"router": "silent"}, {"endpoint_timeout_s": 2.0})
    error = _failure(m)
    assert error == f"router did not report its endpoint within 2 s (log: {m.out / 'logs' / 'router.log'})"
    summary = m.summary()
    assert summary["error"] == error and list(summary["exit_codes"]) == ["router"], summary["exit_codes"]


@pytest.mark.timeout(150)
def test_an_agent_that_never_reports_ready_times_out_and_is_named(mission):
    m = _launch(mission, {"explorer-1": "ready_idle", "photographer-1": "silent"}, {"agents_ready_timeout_s": 15.0})
    error = _failure(m)
    assert error == f"photographer-1 not ready after 15 s (logs: {m.out / 'logs'})"
    assert "world" not in m.summary()["exit_codes"], "the clock never starts without every agent ready"


@pytest.mark.timeout(150)
def test_a_mission_longer_than_the_wall_timeout_is_given_up(mission):
    m = _launch(mission, {"explorer-1": "ready_idle", "photographer-1": "ready_idle"}, {}, "--timeout", "25")
    error = _failure(m)
    assert error == "the mission did not end within 25 s of wall time"
    codes = m.summary()["exit_codes"]
    assert "world" in codes and all(c == 0 for c in codes.values()), codes


@pytest.mark.timeout(150)
def test_the_wall_timeout_counts_while_the_agents_prepare(mission):
    m = _launch(mission, {"explorer-1": "ready_idle", "photographer-1": "silent"}, {}, "--timeout", "6")
    error = _failure(m)
    assert error.startswith("the mission did not end within 6 s of wall time; ") and error.endswith(
        "photographer-1 still preparing"
    ), error


@pytest.mark.timeout(150)
def test_ctrl_c_while_the_agents_prepare_stops_at_once(mission):
    m = _launch(mission, {"explorer-1": "ready_idle", "photographer-1": "silent"}, {})
    m.wait_for(
        lambda: any("--fake silent" in cmd and "--id photographer-1" in cmd for cmd in run_processes(m.run).values()),
        60,
        "the photographer started",
    )
    m.proc.send_signal(signal.SIGINT)
    assert _failure(m, timeout_s=60.0) == "interrupted"  # not after the 300 s agents' timeout
    assert "world" not in m.summary()["exit_codes"]
