"""CPU share of autopilot processes at speed factors 1 and 5, measured side by side.

    python benchmarks/autopilot_cpu.py [--duration-s 10] [--models rigid_body_6dof,point_mass]

For each (model, speed) one standalone autopilot process is started, a real MAVSDK client
(agents.vehicle) connects to each, arms, takes off and streams a slow circle of p+v+a offboard
setpoints at 20 Hz wall, as an agent would. After a warm-up, utime + stime of each autopilot PID
is read from /proc/<pid>/stat over the measuring window; the share is CPU seconds per wall
second (100 % = one full core). Only processes started here are stopped, by PID.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.vehicle import Setpoint, Vehicle  # noqa: E402
from sim.autopilot.launch import StandaloneAutopilot  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """utime + stime of `pid` [s] from /proc/<pid>/stat."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14 and 15 of stat(5)


def fly(v: Vehicle, speed: float, stop: threading.Event, centre) -> None:
    """Circle of radius 3 m at 1 m/s sim around `centre`, sent at 20 Hz wall."""
    t0 = time.monotonic()
    w = 1.0 / 3.0
    while not stop.is_set():
        t = (time.monotonic() - t0) * speed
        c, s = math.cos(w * t), math.sin(w * t)
        v.set_pva((centre[0] + 3 * c, centre[1] + 3 * s, centre[2]), (-s, c, 0.0), (-c * w, -s * w, 0.0), yaw_rad=0.0)
        stop.wait(0.05)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration-s", type=float, default=10.0, help="measuring window [s wall]")
    ap.add_argument("--warmup-s", type=float, default=2.0)
    ap.add_argument("--models", default="rigid_body_6dof", help="comma-separated vehicle models")
    ap.add_argument("--speeds", default="1,5", help="comma-separated speed factors")
    args = ap.parse_args()
    runs = [(m, float(s)) for m in args.models.split(",") for s in args.speeds.split(",")]
    procs, vehicles = [], []
    stop = threading.Event()
    threads = []
    try:
        for k, (model, speed) in enumerate(runs):
            ap_ = StandaloneAutopilot(
                model=model,
                speed=speed,
                sysid=k + 1,  # binds a port, reports it
                start=(10.0 * k, 0.0, 0.0),
                log_level="WARNING",
            ).start()
            procs.append(ap_)
            vehicles.append(Vehicle.connect(autopilot_port=ap_.port, timeout_s=10.0))
        for k, v in enumerate(vehicles):
            v.wait_healthy()
            v.arm()
            v.take_off(3.0, wait=False)
        for k, v in enumerate(vehicles):
            v.telemetry.wait_for(lambda t: t.flight_mode.value == "hold" and t.in_air, 20.0)
            centre = (10.0 * k, 0.0, 3.0)
            v.offboard_start(Setpoint.position((centre[0] + 3.0, 0.0, 3.0), yaw_rad=0.0))
            th = threading.Thread(target=fly, args=(v, runs[k][1], stop, centre), daemon=True)
            th.start()
            threads.append(th)
        time.sleep(args.warmup_s)
        before = [cpu_seconds(p.pid) for p in procs]
        own0 = time.process_time()
        t0 = time.monotonic()
        time.sleep(args.duration_s)
        wall = time.monotonic() - t0
        after = [cpu_seconds(p.pid) for p in procs]
        own = time.process_time() - own0
        print(
            f"autopilot CPU share over {wall:.1f} s wall, side by side "
            f"({len(procs)} autopilots + their MAVSDK clients, {os.cpu_count()} cores):"
        )
        for (model, speed), p, b, a in zip(runs, procs, before, after):
            print(f"  model {model:16s} speed {speed:4g}: {100.0 * (a - b) / wall:5.1f} % of one core (pid {p.pid})")
        print(
            f"  (this process: {len(vehicles)} MAVSDK clients streaming setpoints, "
            f"{100.0 * own / wall:.1f} % of one core, {100.0 * own / wall / len(vehicles):.1f} % each)"
        )
        for v in vehicles:
            mode = v.flight_mode.value
            if mode != "offboard":
                print(f"  warning: vehicle {v.sysid} in {mode}, not offboard")
    finally:
        stop.set()
        for th in threads:
            th.join(1.0)
        for v in vehicles:
            v.close()
        for p in procs:
            p.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
