"""What LiDAR mapping costs an explorer: casting a revolution (the world's side) and inserting it
into an OctoMap OcTree (the explorer's), for a few choices of scan rate, maximum range and
down-sampling, side by side in one run.

    python benchmarks/mapping_cost.py [--scenarios mbs,powerline] [--revolutions 40]

An explorer flies a ring round the structure (10 m up, 20 m out from its boxes' extent, 15 m/s)
and the default LiDAR (sim/world/lidar.py: 32 rings x 1 deg, 10 Hz, 100 m) turns at every 1.5 m of
it. Each setting inserts every k-th revolution, its returns within the maximum range (those
beyond it dropped, rays and all), optionally down-sampled to one return per voxel, into a fresh
0.5 m OcTree. Printed per setting: CPU ms per insert (thread time, so host load does not change
it), the share of one core that costs at speed 1 (ms x 10 Hz / k), the tree's leaves and its
binary size after the ring. The issue's budget is 25 % of one core.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import octomap  # noqa: E402

from agents.site import known_boxes  # noqa: E402
from protocol.geometry import quat_from_yaw  # noqa: E402
from protocol.scenario import load_scenario  # noqa: E402
from sim.world.lidar import LidarConfig, lidar_scan, scan_in_world  # noqa: E402

SCENARIOS = Path(__file__).resolve().parents[1] / "deploy" / "scenarios"
RESOLUTION_M = 0.5
SPEED_M_S, STEP_M = 15.0, 1.5  # one revolution per 0.1 s at 15 m/s
SETTINGS = [  # (every k-th revolution, max range [m], down-sample voxel [m] or 0)
    (1, 100.0, 0.0),
    (1, 40.0, 0.0),
    (1, 40.0, 0.5),
    (2, 40.0, 0.5),
    (5, 40.0, 0.5),
    (5, 25.0, 1.0),
]


def ring_poses(boxes, revolutions: int) -> list[tuple[np.ndarray, tuple]]:
    corners = np.concatenate([b.corners_W() for b in boxes])
    centre = corners.mean(axis=0)
    radius = float(np.max(np.linalg.norm(corners[:, :2] - centre[:2], axis=1))) + 20.0
    poses = []
    for k in range(revolutions):
        a = k * STEP_M / radius
        p = np.array([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), 10.0])
        poses.append((p, quat_from_yaw(a + np.pi / 2)))  # flying along the ring
    return poses


def down_sampled(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One return per voxel of `voxel_m` (the first in the scan)."""
    if voxel_m <= 0.0 or len(points) == 0:
        return points
    _keys, first = np.unique(np.floor(points / voxel_m).astype(np.int64), axis=0, return_index=True)
    return points[np.sort(first)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenarios", default="mbs,powerline")
    p.add_argument("--revolutions", type=int, default=40, help="revolutions cast along the ring")
    args = p.parse_args(argv)
    if args.revolutions < 1:
        p.error(f"--revolutions: must be >= 1, got {args.revolutions}")
    cfg = LidarConfig()
    for name in args.scenarios.split(","):
        path = SCENARIOS / f"{name}.json"
        if not path.is_file():
            p.error(f"--scenarios: no scenario {name!r} in {SCENARIOS}")
        boxes = known_boxes(load_scenario(path))
        scans = []
        cpu0 = time.thread_time()
        for pos, q in ring_poses(boxes, args.revolutions):
            scans.append((pos, scan_in_world(lidar_scan(cfg, boxes, pos, q))))
        cast_ms = (time.thread_time() - cpu0) / len(scans) * 1e3
        returns = np.mean([len(s) for _p, s in scans])
        rays = f"{cfg.rings} x {360 / cfg.azimuth_step_deg:.0f} rays, {returns:.0f} returns"
        print(f"{name}: {len(boxes)} boxes; casting a revolution ({rays}) costs the world")
        print(f"  {cast_ms:.1f} ms CPU, {cast_ms * cfg.rate_hz / 10:.0f} % of a core at {cfg.rate_hz:g} Hz")
        print("  every  max range  voxel   points  insert ms  core %   leaves  binary KB")
        for every, max_range, voxel in SETTINGS:
            tree = octomap.OcTree(RESOLUTION_M)
            used = scans[::every]
            cpu, points = 0.0, 0
            for pos, world in used:
                near = world[np.linalg.norm(world - pos, axis=1) <= max_range]
                pts = down_sampled(near, voxel)
                points += len(pts)
                t0 = time.thread_time()
                tree.insertPointCloud(np.ascontiguousarray(pts, float), pos, maxrange=max_range)
                cpu += time.thread_time() - t0
            ms = cpu / len(used) * 1e3
            share = ms * cfg.rate_hz / every / 10.0
            kb = len(tree.writeBinary()) / 1024
            print(
                f"  {every:>5}  {max_range:>7.0f} m  {voxel:>4.1f} m  {points / len(used):>6.0f}"
                f"  {ms:>9.1f}  {share:>6.0f}  {tree.getNumLeafNodes():>7}  {kb:>9.0f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
