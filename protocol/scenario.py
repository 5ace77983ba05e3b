"""Scenario files: the structure, the GCS, the team's start poses, POI sets and the workspace.

Format (JSON, `"format": "flocksight-scenario/1"`), every length in metres, world frame ENU:

    {
      "format": "flocksight-scenario/1",
      "name": "mbs",                          # letters, digits, '_' or '-'
      "description": "...", "source": "...",  # optional, free text
      "gcs_W": [x, y, z],                     # ground station position
      "antenna_W": [x, y, z],                 # optional: antenna and return-sphere centre
                                              #   (default gcs_W + [0, 0, 5])
      "comm": {"d_max_m": 50, "d_comm_m": 15},
      "workspace": {"min_W": [x, y, z], "max_W": [x, y, z]},   # where drones may fly
      "obstacles": [{"name": "...", "center_W": [..], "size_m": [..], "yaw_rad": 0.0}, ...],
      "planner_obstacles": [...],             # optional: tighter boxes some planners use
      "drones": [{"id": "explorer-1", "start_W": [x, y, z], "yaw_rad": 0.0, "callsign": "..."}],
      "poi_sets": {"10": [[x, y, z], ...], "50": [...]},
      "default_poi_set": "10"
    }

`obstacles` are the structure as the world knows it: they block line of sight and count
collisions. A drone's role is the prefix of its id. Loading checks every field and raises
`ConfigError` naming the first bad one.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol.errors import ConfigError
from protocol.geometry import OrientedBox
from protocol.messages import Vec3
from protocol.vocabulary import DRONE_ID_PATTERN, RUN_PATTERN

FORMAT = "flocksight-scenario/1"
_TOP_KEYS = {
    "format",
    "name",
    "description",
    "source",
    "gcs_W",
    "antenna_W",
    "comm",
    "workspace",
    "obstacles",
    "planner_obstacles",
    "drones",
    "poi_sets",
    "default_poi_set",
    "notes",
}
_MAX_COORD_M = 1.0e4
_DEFAULT_ANTENNA_HEIGHT_M = 5.0


@dataclass(frozen=True)
class BoxSpec:
    name: str
    center_W: Vec3  # [m] [frame ENU]
    size_m: Vec3  # [m] full extents along the box's own axes
    yaw_rad: float = 0.0  # [rad] about world z

    def box(self) -> OrientedBox:
        return OrientedBox.from_size(self.center_W, self.size_m, self.yaw_rad, self.name)


@dataclass(frozen=True)
class DroneSpec:
    drone_id: str  # [-] e.g. "photographer-2"; the prefix is the role
    start_W: Vec3  # [m] [frame ENU] where it stands before take-off
    yaw_rad: float = 0.0  # [rad] initial heading
    callsign: str = ""  # [-] the benchmark's name for it ("changi", ...)

    @property
    def role(self) -> str:
        return role_of(self.drone_id)


@dataclass(frozen=True)
class CommSpec:
    d_max_m: float = 50.0  # [m] radio range to the GCS antenna
    d_comm_m: float = 15.0  # [m] radius of the return sphere around the antenna


@dataclass(frozen=True)
class Scenario:
    name: str
    gcs_W: Vec3
    antenna_W: Vec3
    comm: CommSpec
    workspace_min_W: Vec3
    workspace_max_W: Vec3
    obstacles: tuple[BoxSpec, ...]
    planner_obstacles: tuple[BoxSpec, ...]
    drones: tuple[DroneSpec, ...]
    poi_sets: dict[str, tuple[Vec3, ...]]
    default_poi_set: str
    description: str = ""
    source: str = ""
    path: str = field(default="", compare=False)

    def boxes(self) -> list[OrientedBox]:
        return [b.box() for b in self.obstacles]

    def structure_boxes(self) -> list[OrientedBox]:
        """The boxes that make up the structure to inspect: those centred inside the workspace
        (other obstacles of the site, like a wall near the GCS, are not to be covered)."""
        lo, hi = np.asarray(self.workspace_min_W) - 1.0, np.asarray(self.workspace_max_W) + 1.0
        return [b for b in self.boxes() if np.all(b.center_W >= lo) and np.all(b.center_W <= hi)]

    def planner_boxes(self) -> list[OrientedBox]:
        return [b.box() for b in (self.planner_obstacles or self.obstacles)]

    def pois(self, poi_set: str | None = None) -> tuple[Vec3, ...]:
        name = poi_set or self.default_poi_set
        if name not in self.poi_sets:
            raise ConfigError(
                f"pois: scenario {self.name!r} has no POI set {name!r} (has {', '.join(sorted(self.poi_sets))})"
            )
        return self.poi_sets[name]

    def drones_of(self, role: str) -> tuple[DroneSpec, ...]:
        return tuple(d for d in self.drones if d.role == role)

    def drone(self, drone_id: str) -> DroneSpec:
        for d in self.drones:
            if d.drone_id == drone_id:
                return d
        raise ConfigError(f"drone: {drone_id!r} is not in scenario {self.name!r}")


def role_of(drone_id: str) -> str:
    """'explorer' or 'photographer': the role is the prefix of a drone's id."""
    return drone_id.split("-", 1)[0]


def poi_id(index: int) -> str:
    """The id of the index-th POI of a set, as the world names it."""
    return f"poi-{index:03d}"


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; ConfigError names the file and the first bad field."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"scenario: cannot read {p}: {exc.strerror or exc}") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"scenario {p.name}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    try:
        scenario = scenario_from_dict(raw)
    except ConfigError as exc:
        raise ConfigError(f"scenario {p.name}: {exc}") from None
    object.__setattr__(scenario, "path", str(p.resolve()))
    return scenario


def scenario_from_dict(raw: Any) -> Scenario:
    if not isinstance(raw, dict):
        raise ConfigError("the file must hold a JSON object")
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{sorted(unknown)[0]}: unknown field")
    if raw.get("format") != FORMAT:
        raise ConfigError(f"format: expected {FORMAT!r}, got {raw.get('format')!r}")
    name = _req(raw, "name", "name")
    if not isinstance(name, str) or not re.fullmatch(RUN_PATTERN, name):
        raise ConfigError(f"name: must be 1-48 letters, digits, '_' or '-', got {name!r}")
    gcs = _vec3(_req(raw, "gcs_W", "gcs_W"), "gcs_W")
    antenna = (
        _vec3(raw["antenna_W"], "antenna_W")
        if "antenna_W" in raw
        else (gcs[0], gcs[1], gcs[2] + _DEFAULT_ANTENNA_HEIGHT_M)
    )
    comm = _comm(raw.get("comm", {}))
    ws = _req(raw, "workspace", "workspace")
    if not isinstance(ws, dict) or set(ws) != {"min_W", "max_W"}:
        raise ConfigError('workspace: expected {"min_W": [x, y, z], "max_W": [x, y, z]}')
    ws_min = _vec3(ws["min_W"], "workspace.min_W")
    ws_max = _vec3(ws["max_W"], "workspace.max_W")
    for k, axis in enumerate("xyz"):
        if not ws_min[k] < ws_max[k]:
            raise ConfigError(f"workspace: min_W.{axis} must be below max_W.{axis}")
    obstacles = _boxes(_req(raw, "obstacles", "obstacles"), "obstacles")
    planner = _boxes(raw.get("planner_obstacles", []), "planner_obstacles")
    drones = _drones(_req(raw, "drones", "drones"), obstacles)
    poi_sets = _poi_sets(_req(raw, "poi_sets", "poi_sets"))
    default = raw.get("default_poi_set", next(iter(poi_sets)))
    if default not in poi_sets:
        raise ConfigError(f"default_poi_set: {default!r} is not a key of poi_sets")
    boxes = [b.box() for b in obstacles]
    if any(b.contains(np.asarray(gcs)) for b in boxes):
        raise ConfigError("gcs_W: lies inside an obstacle")
    for text_field in ("description", "source"):
        if not isinstance(raw.get(text_field, ""), str):
            raise ConfigError(f"{text_field}: must be a string")
    return Scenario(
        name=name,
        gcs_W=gcs,
        antenna_W=antenna,
        comm=comm,
        workspace_min_W=ws_min,
        workspace_max_W=ws_max,
        obstacles=obstacles,
        planner_obstacles=planner,
        drones=drones,
        poi_sets=poi_sets,
        default_poi_set=default,
        description=raw.get("description", ""),
        source=raw.get("source", ""),
    )


def _req(d: dict, key: str, where: str) -> Any:
    if key not in d:
        raise ConfigError(f"{where}: missing")
    return d[key]


def _num(v: Any, where: str, lo: float = -_MAX_COORD_M, hi: float = _MAX_COORD_M) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: expected a finite number, got {v!r}")
    if not lo <= v <= hi:
        raise ConfigError(f"{where}: {v} not in [{lo}, {hi}]")
    return float(v)


def _vec3(v: Any, where: str) -> Vec3:
    if not isinstance(v, list) or len(v) != 3:
        raise ConfigError(f"{where}: expected [x, y, z], got {v!r}"[:200])
    return (_num(v[0], f"{where}[0]"), _num(v[1], f"{where}[1]"), _num(v[2], f"{where}[2]"))


def _comm(raw: Any) -> CommSpec:
    if not isinstance(raw, dict):
        raise ConfigError("comm: expected an object")
    unknown = set(raw) - {"d_max_m", "d_comm_m"}
    if unknown:
        raise ConfigError(f"comm.{sorted(unknown)[0]}: unknown field")
    d_max = _num(raw.get("d_max_m", 50.0), "comm.d_max_m", 1.0, 1e5)
    d_comm = _num(raw.get("d_comm_m", 15.0), "comm.d_comm_m", 0.5, 1e5)
    if d_comm > d_max:
        raise ConfigError("comm.d_comm_m: the return sphere must fit inside d_max_m")
    return CommSpec(d_max, d_comm)


def _boxes(raw: Any, where: str) -> tuple[BoxSpec, ...]:
    if not isinstance(raw, list):
        raise ConfigError(f"{where}: expected a list of boxes")
    out = []
    for i, b in enumerate(raw):
        w = f"{where}[{i}]"
        if not isinstance(b, dict):
            raise ConfigError(f"{w}: expected an object")
        unknown = set(b) - {"name", "center_W", "size_m", "yaw_rad", "label"}
        if unknown:
            raise ConfigError(f"{w}.{sorted(unknown)[0]}: unknown field")
        size = _vec3(_req(b, "size_m", f"{w}.size_m"), f"{w}.size_m")
        if min(size) <= 0.0:
            raise ConfigError(f"{w}.size_m: every extent must be > 0")
        out.append(
            BoxSpec(
                str(b.get("name", f"box{i}")),
                _vec3(_req(b, "center_W", f"{w}.center_W"), f"{w}.center_W"),
                size,
                _num(b.get("yaw_rad", 0.0), f"{w}.yaw_rad", -7.0, 7.0),
            )
        )
    return tuple(out)


def _drones(raw: Any, obstacles: tuple[BoxSpec, ...]) -> tuple[DroneSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise ConfigError("drones: expected a non-empty list")
    boxes = [b.box() for b in obstacles]
    out: list[DroneSpec] = []
    for i, d in enumerate(raw):
        w = f"drones[{i}]"
        if not isinstance(d, dict):
            raise ConfigError(f"{w}: expected an object")
        unknown = set(d) - {"id", "start_W", "yaw_rad", "callsign"}
        if unknown:
            raise ConfigError(f"{w}.{sorted(unknown)[0]}: unknown field")
        drone_id = _req(d, "id", f"{w}.id")
        if not isinstance(drone_id, str) or not re.fullmatch(DRONE_ID_PATTERN, drone_id):
            raise ConfigError(f"{w}.id: must look like explorer-1 or photographer-2, got {drone_id!r}")
        if any(o.drone_id == drone_id for o in out):
            raise ConfigError(f"{w}.id: {drone_id} appears twice")
        start = _vec3(_req(d, "start_W", f"{w}.start_W"), f"{w}.start_W")
        if any(b.contains(np.asarray(start)) for b in boxes):
            raise ConfigError(f"{w}.start_W: {drone_id} starts inside an obstacle")
        out.append(
            DroneSpec(
                drone_id, start, _num(d.get("yaw_rad", 0.0), f"{w}.yaw_rad", -7.0, 7.0), str(d.get("callsign", ""))
            )
        )
    return tuple(out)


def _poi_sets(raw: Any) -> dict[str, tuple[Vec3, ...]]:
    if not isinstance(raw, dict) or not raw:
        raise ConfigError("poi_sets: expected an object of named POI lists")
    out = {}
    for name, pois in raw.items():
        if not isinstance(pois, list) or not pois:
            raise ConfigError(f"poi_sets.{name}: expected a non-empty list of [x, y, z]")
        out[str(name)] = tuple(_vec3(p, f"poi_sets.{name}[{i}]") for i, p in enumerate(pois))
    return out
