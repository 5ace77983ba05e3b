"""The lockstep clock on whole missions of real processes: the result does not depend on the host's
load, no message reaches its receiver after its tick, and a participant that freezes is dropped
instead of freezing the run."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from tests.multiprocess.conftest import load_result
from tests.multiprocess.mission import Mission
from tests.multiprocess.processes import run_processes, wait_for

SMALL = ("--scenario", "small", "--speed", "max", "--timeout", "400", "--quiet")


def _burners(n: int) -> list[subprocess.Popen]:
    """`n` processes that burn a core each (ended by PID by the caller)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def _end(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.kill()
    for p in procs:
        p.wait(timeout=10)


def _run(out, *extra: str) -> tuple[dict, dict, float]:
    t0 = time.monotonic()
    with Mission(out, *SMALL, *extra) as m:
        assert m.wait(timeout_s=450) == 0, m.stdout[-2000:] + m.stderr[-2000:]
    return load_result(out, "summary.json"), load_result(out, "lockstep.json"), time.monotonic() - t0


@pytest.mark.timeout(1000)
def test_a_mission_gives_the_same_result_on_an_idle_and_on_a_loaded_host(tmp_path):
    idle, idle_clock, idle_wall = _run(tmp_path / "idle")
    burners = _burners(2)
    try:
        loaded, loaded_clock, loaded_wall = _run(tmp_path / "loaded")
    finally:
        _end(burners)
    for clock in (idle_clock, loaded_clock):
        assert clock["dropped"] == [], clock
        assert set(clock["late_messages"].values()) == {0}, clock["late_messages"]
    assert idle["collisions"] == 0 and loaded["collisions"] == 0
    what = (
        f"idle: score {idle['score']:.4f}, scoring {idle['scoring_duration_s']:.2f} s, "
        f"{idle_clock['sim_s_per_wall_s']} sim s/wall s ({idle_wall:.0f} s wall); loaded: score "
        f"{loaded['score']:.4f}, scoring {loaded['scoring_duration_s']:.2f} s, "
        f"{loaded_clock['sim_s_per_wall_s']} sim s/wall s ({loaded_wall:.0f} s wall)"
    )
    assert abs(idle["score"] - loaded["score"]) <= 0.01, what
    assert loaded["scoring_duration_s"] == pytest.approx(idle["scoring_duration_s"], rel=0.03), what
    assert idle["assignments"] == loaded["assignments"], what


FROZEN = """
import sys, threading
from protocol.keys import RunNamespace
from protocol.transport.bus import BusConfig, open_bus
from protocol.transport.runtime import wait_for_clock
with open_bus(BusConfig(router_endpoint=sys.argv[1]), RunNamespace(sys.argv[2])) as bus:
    clock = wait_for_clock(bus, threading.Event(), member="observer-1")
    print("JOINED", clock.k, flush=True)
    threading.Event().wait()  # joined, and never done with a tick: as a frozen process
"""


@pytest.mark.timeout(600)
def test_a_participant_that_stops_answering_is_named_and_dropped_and_the_mission_ends(tmp_path):
    with Mission(tmp_path / "results", *SMALL, "--explorers", "1", "--photographers", "1") as m:
        endpoint = _router_endpoint(m)  # (it joins while the team prepares, or later: either is a member)
        frozen = subprocess.Popen([sys.executable, "-c", FROZEN, endpoint, m.run], stdout=subprocess.PIPE, text=True)
        try:
            assert m.wait(timeout_s=400) == 0, m.stdout[-2000:] + m.stderr[-2000:]
        finally:
            frozen.kill()
            frozen.wait(timeout=10)
    clock = load_result(m.out, "lockstep.json")
    assert clock["dropped"] == ["observer-1"], clock
    router_log = (m.out / "logs" / "router.log").read_text()
    assert "observer-1 did not finish tick" in router_log and "dropped" in router_log
    assert load_result(m.out, "summary.json")["score"] > 0.5


def _router_endpoint(m: Mission) -> str:
    """The router's endpoint, from the command line of the run's GCS (`--router EP`)."""

    def find() -> str | None:
        for args in run_processes(m.run).values():
            parts = args.split()
            if "gcs" in parts and "--router" in parts:
                return parts[parts.index("--router") + 1]
        return None

    return str(wait_for(find, 60.0, "the run's GCS"))
