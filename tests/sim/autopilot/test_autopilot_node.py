"""`flocksight autopilot` attached to a run (sim.autopilot.node), in both of its port forms.

`--mavlink-listen 0` must bind and report its port before the run's clock exists (the launcher
reads the port to start the agent, and the world, which starts the clock, waits for the agents);
`--mavlink-port P` is the PX4 form of the README's attach example. Each must fly on the clock it
is given and publish its ground truth.
"""

import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocol import keys
from protocol.keys import RunNamespace
from protocol.messages import ClockInfo, VehicleState
from protocol.transport.bus import BusConfig, open_bus
from protocol.transport.ports import udp_endpoint_port
from sim.autopilot.launch import REPO_ROOT
from tests.multiprocess.conftest import read_ready

from autopilot_rawlink import RawLink

pytestmark = pytest.mark.timeout(90)

SMALL = REPO_ROOT / "deploy" / "scenarios" / "small.json"


def start(log: Path, *args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", MAVLINK20="1")
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        cwd=REPO_ROOT,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=open(log, "wb"),
        start_new_session=True,
    )


def stop(procs: list[subprocess.Popen]) -> list[int]:
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(timeout=10.0))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait(timeout=5.0))
        p.stdout.close()
    return codes


@pytest.mark.parametrize("form", ["listen", "px4"])
def test_an_attached_autopilot_flies_on_the_run_clock(form, tmp_path):
    run = f"t{secrets.token_hex(4)}"
    procs: list[subprocess.Popen] = []
    client = RawLink.listening(sysid=5) if form == "px4" else None
    try:
        procs.append(
            start(
                tmp_path / "router.log",
                "sim.router",
                "--run",
                run,
                "--scenario",
                str(SMALL),
                "--listen",
                "tcp/127.0.0.1:0",
            )
        )
        router = read_ready(procs[0], "the router")
        where = ["--mavlink-listen", "0"] if form == "listen" else ["--mavlink-port", str(client.port)]
        procs.append(
            start(
                tmp_path / "autopilot.log",
                "sim.autopilot.node",
                "--run",
                run,
                "--router",
                router,
                "--drone-id",
                "photographer-5",
                "--sysid",
                "5",
                "--start",
                "3,4,0",
                *where,
            )
        )
        if form == "listen":  # reported with no clock anywhere yet
            client = RawLink.to(udp_endpoint_port(read_ready(procs[1], "the autopilot")), sysid=5)
        with open_bus(BusConfig(router_endpoint=router), RunNamespace(run)) as bus:
            truth = bus.subscribe(keys.truth(bus.ns, "photographer-5"), VehicleState, capacity=64)
            epoch = time.time()
            states: list[VehicleState] = []
            deadline = time.monotonic() + 30.0
            while not states:  # announce the clock, as the world does, until the truth flows
                assert time.monotonic() < deadline, (tmp_path / "autopilot.log").read_text()[-2000:]
                bus.publish(
                    keys.clock(bus.ns), ClockInfo(t_s=time.time() - epoch, run=run, epoch_wall_s=epoch, speed=2.0)
                )
                states += [msg for _key, msg in truth.drain()]
                time.sleep(0.1)  # paces the announcements (the world sends one every 0.5 s)
            truth.close()
        s = states[-1]
        assert s.drone_id == "photographer-5" and s.p_W == pytest.approx((3.0, 4.0, 0.0))
        assert 0.0 <= s.t_s <= 2.0 * (time.time() - epoch) + 0.01  # on the run's clock (speed 2)
        client.send_heartbeat()
        hb = client.heartbeat(5.0)
        assert hb is not None and hb.get_srcSystem() == 5
    finally:
        codes = stop(procs)
        if client is not None:
            client.close()
    assert codes == [0, 0], codes
