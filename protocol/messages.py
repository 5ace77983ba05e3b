"""Every message FlockSight sends, one frozen dataclass each, with unit and frame on every field.

Conventions (STYLE.md): `t_s` first (sim seconds), `VERSION` on the class, world frame ENU (`_W`),
quaternions scalar-first [w, x, y, z] body -> world (`q_BW`). Field metadata carries the bounds the
codec checks at decode: `rng` (closed numeric range), `choices` (allowed strings, or a function
returning them), `max_len` (strings and lists), `pattern` (regex a string must match).
`protocol/codec.py` is the only code that turns these into bytes and back; `protocol/topics.py`
says which of them travels on which key.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import ClassVar

from protocol import vocabulary as vocab  # what each string field may say

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def vec3(v: Iterable[float]) -> Vec3:
    """A Vec3 field's value from any 3-vector (tuple, list, numpy array)."""
    x, y, z = v
    return (float(x), float(y), float(z))


_POS_M = (-1.0e5, 1.0e5)  # sanity bound on any coordinate [m]
_VEL_M_S = (-500.0, 500.0)
_RATE_RAD_S = (-1.0e3, 1.0e3)
_T_S = (-1.0e9, 1.0e10)  # sim time; unix time when run at speed 1 with epoch 0
_UNIT = (0.0, 1.0)
_COUNT = (0, 2**31 - 1)
PLAN_MAX_POINTS = 1200  # a planned path's samples (10 minutes at 0.5 s)


def _m(**kw) -> dict:
    return dict(kw)


# A drone id field is `field(metadata=_DRONE_ID)`: the field() call stays at the use site, where type
# checkers' dataclass support recognises it as a field without a default.
_DRONE_ID = _m(pattern=vocab.DRONE_ID_PATTERN)


@dataclass(frozen=True, slots=True)
class ClockInfo:
    """The sim clock, announced by the world on `clock` (latest value). See protocol/clock.py."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] sim time when sent
    run: str = field(metadata=_m(pattern=vocab.RUN_PATTERN))  # [-] run namespace
    epoch_wall_s: float = field(metadata=_m(rng=(0.0, 1.0e11)))  # [s] wall time of sim t = 0
    speed: float = field(metadata=_m(rng=(0.0, 100.0)))  # [-] sim s per wall s (lockstep: the cap, 0: none)
    # Lockstep (protocol/transport/lockstep.py): sim time advances in ticks of `tick_s` granted by the router
    # once every participant is done; `speed` is then at most that many sim s per wall s (0: max).
    lockstep: bool = False
    tick_s: float = field(default=0.0, metadata=_m(rng=(0.0, 1.0)))  # [s] sim time of one tick


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Ground-truth vehicle state. Published by sim/autopilot on `sim/truth/<id>` (latest value)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] sim time of the sample
    drone_id: str = field(metadata=_DRONE_ID)  # [-] stable id, e.g. "photographer-2"
    p_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU] position
    v_W: Vec3 = field(metadata=_m(rng=_VEL_M_S))  # [m/s] [frame ENU] velocity
    q_BW: Quat = field(metadata=_m(rng=(-1.0, 1.0), unit_norm=True))  # [-] [w,x,y,z] body -> world
    w_B: Vec3 = field(metadata=_m(rng=_RATE_RAD_S))  # [rad/s] [frame body FLU] angular velocity
    armed: bool = False  # [-]
    in_air: bool = False  # [-]


@dataclass(frozen=True, slots=True)
class PlannedPath:
    """Where a drone plans to be: `points_W[k]` at sim time t0_s + k * dt_s, at rest at the last
    point afterwards (a drone may run late on it, waiting or settling; never early). Empty: no
    plan (hovering, or flying something not planned ahead). Sent in the drone's status and relayed
    in the traffic, so drones can check their own plans against the others' out of comm too."""

    t0_s: float = field(default=0.0, metadata=_m(rng=_T_S))  # [s] sim time of points_W[0]
    dt_s: float = field(default=0.0, metadata=_m(rng=(0.0, 60.0)))  # [s] between points
    points_W: tuple[Vec3, ...] = field(default=(), metadata=_m(max_len=PLAN_MAX_POINTS, rng=_POS_M))  # [m] [frame ENU]


NO_PLAN = PlannedPath()


@dataclass(frozen=True, slots=True)
class DroneStatus:
    """A drone's heartbeat to the GCS on `up/<id>/status` (latest value, ~1 Hz)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    role: str = field(metadata=_m(choices=vocab.ROLES))  # [-]
    p_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU] position the drone believes
    v_W: Vec3 = field(metadata=_m(rng=_VEL_M_S))  # [m/s] [frame ENU]
    yaw_rad: float = field(metadata=_m(rng=(-7.0, 7.0)))  # [rad] heading, ENU (0 = +x)
    activity: str = field(metadata=_m(choices=vocab.ACTIVITIES))  # [-]
    assignment_id: str = field(default="", metadata=_m(max_len=96))  # [-] "" when none
    coverage_done: bool = False  # [-] explorer: its coverage pattern is flown
    outbox_pending: int = field(default=0, metadata=_m(rng=_COUNT))  # [-] messages awaiting ack
    in_air: bool = False  # [-]
    plan: PlannedPath = NO_PLAN  # [-] the flight it is on, if planned ahead
    # [-] the drones it hovers for now, waiting for them to pass (so that two drones each waiting
    # for the other can tell, and one goes first)
    giving_way_to: tuple[str, ...] = field(default=(), metadata=_m(max_len=32, pattern=vocab.DRONE_ID_PATTERN))
    on_contract: bool = False  # [-] keeping to what the GCS approved for it (flight, delayed start, rest)


@dataclass(frozen=True, slots=True)
class DetectedPoi:
    """One point of interest as an explorer saw it."""

    poi_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    p_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU] position
    n_W: Vec3 = field(metadata=_m(rng=(-1.0, 1.0), unit_norm=True))  # [-] [frame ENU] surface normal
    t_detected_s: float = field(metadata=_m(rng=_T_S))  # [s] first seen


@dataclass(frozen=True, slots=True)
class PoiDetections:
    """POIs seen by an explorer. From the world on `sim/sensors/<id>/detections` (report_id "")
    and from the explorer to the GCS on `up/<id>/detections` (queued until acknowledged)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-] the explorer
    report_id: str = field(metadata=_m(max_len=96))  # [-] acknowledged by id; "" from the sensor
    pois: tuple[DetectedPoi, ...] = field(metadata=_m(max_len=512))


@dataclass(frozen=True, slots=True)
class AssignedPoi:
    """One POI of a cluster, in visiting order."""

    poi_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    p_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU]
    n_W: Vec3 = field(metadata=_m(rng=(-1.0, 1.0), unit_norm=True))  # [-] [frame ENU] surface normal


# The GCS's clusters hold N_C = 3 POIs, or up to this many when a batch is shared among the
# photographers; the photographers compile their SCP subproblems for clusters this big up front.
BATCH_CLUSTER_POIS = 4


@dataclass(frozen=True, slots=True)
class Assignment:
    """A cluster for one photographer, on `gcs/out/<id>/assignment` (queued until acknowledged)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    assignment_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    drone_id: str = field(metadata=_DRONE_ID)  # [-] the photographer
    pois: tuple[AssignedPoi, ...] = field(metadata=_m(max_len=64))  # [-] in visiting order
    home_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU] where to wait afterwards
    return_radius_m: float = field(metadata=_m(rng=(0.1, 1.0e4)))  # [m] d_COMM around the GCS antenna
    antenna_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU] GCS antenna
    approve_plans: bool = False  # [-] propose each flight (FlightPlan) and fly it once approved


@dataclass(frozen=True, slots=True)
class AssignmentProgress:
    """A drone's phase change on `up/<id>/progress` (queued until acknowledged). Photographers
    report per assignment; an explorer reports its coverage under assignment id "<id>-coverage"."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] when the phase began
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    report_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    assignment_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    phase: str = field(metadata=_m(choices=vocab.PHASES))  # [-]
    pois_captured: tuple[str, ...] = field(default=(), metadata=_m(max_len=64))  # [-] so far
    compute_s: float = field(default=0.0, metadata=_m(rng=(0.0, 1.0e4)))  # [s] CPU time spent planning
    detail: str = field(default="", metadata=_m(max_len=256))  # [-] e.g. why it failed
    planning_s: float = field(default=0.0, metadata=_m(rng=(0.0, 1.0e5)))  # [s] sim time hovered while planning


@dataclass(frozen=True, slots=True)
class CaptureRequest:
    """A photographer triggers its camera: `sim/camera/<id>/capture`; the world answers a PhotoRecord."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    photo_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]


# [-] A POI is done once a photo of at least this quality reaches the GCS; poorer ones count but it
# goes out again. The GCS credits by it and a photographer re-shoots below it: one number for both.
GOOD_PHOTO_Q = 0.7


@dataclass(frozen=True, slots=True)
class PhotoPoi:
    """What one photo shows of one POI: its quality terms (FACTS.md scoring)."""

    poi_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    q: float = field(metadata=_m(rng=_UNIT))  # [-] q_seen * q_blur * q_res * q_area (0 below 0.2)
    q_blur: float = field(metadata=_m(rng=_UNIT))  # [-]
    q_res: float = field(metadata=_m(rng=_UNIT))  # [-]
    q_area: float = field(metadata=_m(rng=_UNIT))  # [-]
    depth_m: float = field(metadata=_m(rng=(0.0, 1.0e4)))  # [m] along the optical axis


@dataclass(frozen=True, slots=True)
class PhotoRecord:
    """A photo: from the world on `sim/camera/<id>/photo`, then up to the GCS on `up/<id>/photo`
    (queued until acknowledged). Carries the pose it was taken from and the POIs it shows."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] capture time
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    photo_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    p_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU] vehicle position at capture
    v_W: Vec3 = field(metadata=_m(rng=_VEL_M_S))  # [m/s] [frame ENU]
    q_BW: Quat = field(metadata=_m(rng=(-1.0, 1.0), unit_norm=True))  # [-] attitude at capture
    pois: tuple[PhotoPoi, ...] = field(metadata=_m(max_len=512))  # [-] POIs with q > 0


def _ack_kinds() -> tuple[str, ...]:
    # The ACKED topics' names. protocol/topics.py declares them and is built from these classes, so
    # it is imported when an Ack is checked, not when this module loads.
    from protocol.topics import ACKED_NAMES

    return ACKED_NAMES


@dataclass(frozen=True, slots=True)
class Ack:
    """Receipt for queued messages: GCS -> drone on `gcs/out/<id>/ack`, drone -> GCS on `up/<id>/ack`."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-] the drone whose link this ack travels
    kind: str = field(metadata=_m(choices=_ack_kinds))  # [-] what is acknowledged: an ACKED topic's name
    ids: tuple[str, ...] = field(metadata=_m(max_len=1024))  # [-] report / photo / assignment ids


@dataclass(frozen=True, slots=True)
class Command:
    """An order from the GCS on `gcs/out/<id>/command` (queued until acknowledged)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    command_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-]
    command: str = field(metadata=_m(choices=vocab.COMMANDS))  # [-]


@dataclass(frozen=True, slots=True)
class TrafficEntry:
    """Where another drone was when the GCS last heard from it."""

    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    p_W: Vec3 = field(metadata=_m(rng=_POS_M))  # [m] [frame ENU]
    v_W: Vec3 = field(metadata=_m(rng=_VEL_M_S))  # [m/s] [frame ENU]
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] time of that status
    plan: PlannedPath = NO_PLAN  # [-] its planned flight then, if any
    giving_way_to: tuple[str, ...] = field(default=(), metadata=_m(max_len=32, pattern=vocab.DRONE_ID_PATTERN))
    on_contract: bool = False  # [-] then keeping to its contract, as it says and as the GCS finds it


@dataclass(frozen=True, slots=True)
class Traffic:
    """The other drones the GCS hears, for one drone in comm, on `gcs/out/<id>/traffic` (latest
    value, ~2 Hz). Drones never talk to each other; this is how they learn where the others are."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-] the recipient
    others: tuple[TrafficEntry, ...] = field(metadata=_m(max_len=256))  # [-]


@dataclass(frozen=True, slots=True)
class MissionStatus:
    """The GCS's view of the mission on `gcs/status` (latest value, ~1 Hz), for operators."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    state: str = field(metadata=_m(choices=vocab.MISSION_STATES))  # [-]
    pois_detected: int = field(metadata=_m(rng=_COUNT))  # [-]
    pois_credited: int = field(metadata=_m(rng=_COUNT))  # [-]
    quality_sum: float = field(metadata=_m(rng=(0.0, 1.0e6)))  # [-] sum of best q over credited POIs
    assignments_active: int = field(metadata=_m(rng=_COUNT))  # [-]
    drones_in_comm: tuple[str, ...] = field(metadata=_m(max_len=256))  # [-]
    detail: str = field(default="", metadata=_m(max_len=256))  # [-]


LOCKSTEP_NAME_PATTERN = r"^[a-z][a-z0-9-]{0,47}$"


@dataclass(frozen=True, slots=True)
class Tick:
    """The router's grant of lockstep tick `k` (sim time `t_s` = k x tick) on `lockstep/tick`."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] sim time of the tick
    k: int = field(metadata=_m(rng=_COUNT))  # [-] tick number


@dataclass(frozen=True, slots=True)
class TickDone:
    """A participant is done with tick `k` (k = -1: still working, alive) on `lockstep/done/<name>`."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] sim time of the tick
    name: str = field(metadata=_m(pattern=LOCKSTEP_NAME_PATTERN))  # [-] participant, e.g. autopilot-explorer-1
    k: int = field(metadata=_m(rng=(-1, 2**31 - 1)))  # [-] tick done; -1: a keep-alive
    late: int = field(default=0, metadata=_m(rng=_COUNT))  # [-] messages that reached it after their tick so far


@dataclass(frozen=True, slots=True)
class AgentReady:
    """An agent has finished preparing (loading its planner, compiling its QPs) and waits for the
    mission clock; on `ready/<id>`. The launcher starts the world (and the clock) once every agent
    of the team is ready."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s] sim time, 0 while no clock runs yet
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    prepare_s: float = field(default=0.0, metadata=_m(rng=(0.0, 1.0e4)))  # [s] wall time it took


@dataclass(frozen=True, slots=True)
class LinkCount:
    """Relay counters for one drone's link."""

    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    up_forwarded: int = field(metadata=_m(rng=_COUNT))  # [-] drone -> GCS messages passed
    up_dropped: int = field(metadata=_m(rng=_COUNT))  # [-] drone -> GCS messages withheld
    down_forwarded: int = field(metadata=_m(rng=_COUNT))  # [-]
    down_dropped: int = field(metadata=_m(rng=_COUNT))  # [-]
    in_comm: bool = False  # [-] gate open at the last check


@dataclass(frozen=True, slots=True)
class RelayStats:
    """Relay counters on `sim/relay/stats` (latest value, ~1 Hz)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    links: tuple[LinkCount, ...] = field(metadata=_m(max_len=256))  # [-]


@dataclass(frozen=True, slots=True)
class FlightPlan:
    """A flight a drone asks the GCS to approve before flying it, on `up/<id>/flight_plan`
    (queued until acknowledged): its timed plan on sim time. An empty plan withdraws the drone's
    approved one (it is done with it)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-]
    plan_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-] unique per drone
    assignment_id: str = field(default="", metadata=_m(max_len=96))  # [-] "" outside assignments
    plan: PlannedPath = NO_PLAN  # [-] the flight, as it would start
    late_s_per_s: float = field(default=0.0, metadata=_m(rng=(0.0, 10.0)))  # [s/s] it may fall behind by (stops)


@dataclass(frozen=True, slots=True)
class PlanVerdict:
    """The GCS's answer to a FlightPlan, on `gcs/out/<id>/plan_verdict` (queued until
    acknowledged): fly it as proposed, `delay_s` later, or re-plan it clear of `plans` (the
    approved flights of `conflicting`, for keep-outs)."""

    VERSION: ClassVar[int] = 1
    t_s: float = field(metadata=_m(rng=_T_S))  # [s]
    drone_id: str = field(metadata=_DRONE_ID)  # [-] the proposer
    plan_id: str = field(metadata=_m(pattern=vocab.MSG_ID_PATTERN))  # [-] the FlightPlan answered
    verdict: str = field(metadata=_m(choices=vocab.VERDICTS))  # [-]
    delay_s: float = field(default=0.0, metadata=_m(rng=(0.0, 3600.0)))  # [s] "delay": start this much later
    conflicting: tuple[str, ...] = field(default=(), metadata=_m(max_len=32, pattern=vocab.DRONE_ID_PATTERN))  # [-]
    plans: tuple[PlannedPath, ...] = field(default=(), metadata=_m(max_len=32))  # [-] theirs, in that order


MESSAGE_TYPES: tuple[type, ...] = (
    ClockInfo,
    Tick,
    TickDone,
    VehicleState,
    DroneStatus,
    PoiDetections,
    Assignment,
    AssignmentProgress,
    CaptureRequest,
    PhotoRecord,
    Ack,
    Command,
    MissionStatus,
    RelayStats,
    Traffic,
    AgentReady,
    FlightPlan,
    PlanVerdict,
)
