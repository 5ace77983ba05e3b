"""Message round trips, and every way a bad message is rejected with a reason."""

import math

import msgpack
import pytest

from protocol.codec import MAX_MESSAGE_BYTES, decode, encode
from protocol.errors import DecodeError
from protocol.messages import (
    MESSAGE_TYPES,
    Ack,
    AgentReady,
    AssignedPoi,
    Assignment,
    AssignmentProgress,
    CaptureRequest,
    ClockInfo,
    Command,
    DetectedPoi,
    DroneStatus,
    FlightPlan,
    LinkCount,
    MissionStatus,
    PhotoPoi,
    PhotoRecord,
    PlannedPath,
    PlanVerdict,
    PoiDetections,
    RelayStats,
    Tick,
    TickDone,
    Traffic,
    TrafficEntry,
    VehicleState,
)

SAMPLES = [
    ClockInfo(t_s=1.0, run="r1", epoch_wall_s=1.7e9, speed=4.0),
    VehicleState(
        t_s=2.0,
        drone_id="explorer-1",
        p_W=(1.0, 2.0, 3.0),
        v_W=(0.1, 0.0, -0.2),
        q_BW=(1.0, 0.0, 0.0, 0.0),
        w_B=(0.0, 0.0, 0.5),
        armed=True,
        in_air=True,
    ),
    DroneStatus(
        t_s=3.0,
        drone_id="photographer-2",
        role="photographer",
        p_W=(0.0, 0.0, 5.0),
        v_W=(0, 0, 0),
        yaw_rad=1.0,
        activity="idle",
        outbox_pending=2,
        in_air=True,
        giving_way_to=("photographer-1",),
    ),
    PoiDetections(
        t_s=4.0,
        drone_id="explorer-2",
        report_id="explorer-2/d0001",
        pois=(DetectedPoi("poi-001", (1.0, 2.0, 3.0), (0.0, -1.0, 0.0), 3.5),),
    ),
    Assignment(
        t_s=5.0,
        assignment_id="a0001-photographer-1",
        drone_id="photographer-1",
        pois=(AssignedPoi("poi-001", (1.0, 2.0, 3.0), (1.0, 0.0, 0.0)),),
        home_W=(0.0, -25.0, 5.0),
        return_radius_m=15.0,
        antenna_W=(0.0, -25.0, 5.0),
    ),
    AssignmentProgress(
        t_s=6.0,
        drone_id="photographer-1",
        report_id="a0001/01-accepted",
        assignment_id="a0001-photographer-1",
        phase="accepted",
        pois_captured=("poi-001",),
    ),
    CaptureRequest(t_s=7.0, drone_id="photographer-1", photo_id="photographer-1/p0001"),
    PhotoRecord(
        t_s=7.0,
        drone_id="photographer-1",
        photo_id="photographer-1/p0001",
        p_W=(0, 0, 1),
        v_W=(0, 0, 0),
        q_BW=(0.0, 0.0, 0.0, 1.0),
        pois=(PhotoPoi("poi-001", q=0.9, q_blur=0.95, q_res=1.0, q_area=0.95, depth_m=6.0),),
    ),
    Ack(t_s=8.0, drone_id="explorer-1", kind="detections", ids=("explorer-1/d0001",)),
    Command(t_s=9.0, drone_id="explorer-1", command_id="c-explorer-1/land", command="land"),
    MissionStatus(
        t_s=10.0,
        state="running",
        pois_detected=3,
        pois_credited=1,
        quality_sum=0.9,
        assignments_active=1,
        drones_in_comm=("explorer-1",),
    ),
    RelayStats(t_s=11.0, links=(LinkCount("explorer-1", 1, 2, 3, 4, True),)),
    Traffic(
        t_s=12.0,
        drone_id="photographer-1",
        others=(
            TrafficEntry("photographer-2", (1.0, 2.0, 3.0), (0.5, 0.0, 0.0), 11.5),
            TrafficEntry(
                "photographer-3",
                (1.0, 2.0, 3.0),
                (0.5, 0.0, 0.0),
                11.5,
                PlannedPath(11.0, 0.25, ((0.9, 2.0, 3.0), (1.0, 2.0, 3.0))),
                ("photographer-1",),
            ),
        ),
    ),
    AgentReady(t_s=0.0, drone_id="photographer-3", prepare_s=6.5),
    FlightPlan(
        t_s=12.0,
        drone_id="photographer-1",
        plan_id="photographer-1/plan-003",
        assignment_id="a-7",
        plan=PlannedPath(t0_s=12.5, dt_s=0.25, points_W=((0.0, 0.0, 5.0), (1.0, 0.0, 5.0))),
    ),
    PlanVerdict(
        t_s=12.1,
        drone_id="photographer-1",
        plan_id="photographer-1/plan-003",
        verdict="delay",
        delay_s=1.3,
        conflicting=("photographer-2",),
        plans=(PlannedPath(t0_s=10.0, dt_s=0.25, points_W=((5.0, 0.0, 5.0),)),),
    ),
    ClockInfo(t_s=3.0, run="r1", epoch_wall_s=1.7e9, speed=0.0, lockstep=True, tick_s=0.02),
    Tick(t_s=0.4, k=20),
    TickDone(t_s=0.4, name="autopilot-explorer-1", k=20, late=0),
    TickDone(t_s=0.4, name="world", k=-1),
]


def test_every_type_has_a_sample():
    assert {type(s) for s in SAMPLES} == set(MESSAGE_TYPES)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(msg):
    assert decode(encode(msg), type(msg)) == msg


def _raw(msg) -> dict:
    return msgpack.unpackb(encode(msg))


def _reason(data: bytes, expected=None) -> str:
    with pytest.raises(DecodeError) as err:
        decode(data, expected)
    return err.value.reason


def test_garbage_and_envelope():
    assert _reason(b"\xc1\xff\x00") == "not_msgpack"
    assert _reason(msgpack.packb([1, 2, 3])) == "bad_envelope"
    assert _reason(msgpack.packb({"type": "Nope", "v": 1, "body": {}})) == "unknown_type"
    assert _reason("text") == "not_bytes"


def test_oversized_is_rejected_before_parsing():
    assert _reason(b"\x00" * (MAX_MESSAGE_BYTES + 1)) == "oversized"


def test_wrong_version():
    raw = _raw(SAMPLES[1])
    raw["v"] = 99
    assert _reason(msgpack.packb(raw)) == "wrong_version"


def test_unexpected_type():
    assert _reason(encode(SAMPLES[0]), VehicleState) == "unexpected_type"


@pytest.mark.parametrize(
    "field, value, reason",
    [
        ("p_W", [1.0, 2.0], "bad_field"),  # wrong length
        ("p_W", [1.0, "x", 3.0], "bad_field"),  # not a number
        ("p_W", [1.0, math.nan, 3.0], "bad_field"),  # not finite
        ("p_W", [1.0, 2.0, 1e9], "out_of_range"),  # absurd coordinate
        ("q_BW", [0.5, 0.0, 0.0, 0.0], "bad_field"),  # not a unit quaternion
        ("drone_id", "robot-1", "bad_field"),  # not a drone id
        ("armed", 1, "bad_field"),  # int is not a bool
        ("extra", 1, "bad_field"),  # unknown field
    ],
)
def test_bad_fields(field, value, reason):
    raw = _raw(SAMPLES[1])
    raw["body"][field] = value
    assert _reason(msgpack.packb(raw), VehicleState) == reason


def test_missing_field_and_bad_choice():
    raw = _raw(SAMPLES[1])
    del raw["body"]["p_W"]
    assert _reason(msgpack.packb(raw)) == "bad_field"
    raw = _raw(SAMPLES[2])
    raw["body"]["activity"] = "dancing"
    assert _reason(msgpack.packb(raw)) == "bad_field"


def test_nested_items_are_checked():
    raw = _raw(SAMPLES[3])
    raw["body"]["pois"][0]["n_W"] = [0.0, 0.0, 0.0]
    assert _reason(msgpack.packb(raw)) == "bad_field"
    raw = _raw(SAMPLES[7])
    raw["body"]["pois"][0]["q"] = 1.5
    assert _reason(msgpack.packb(raw)) == "out_of_range"


def test_too_many_items():
    raw = _raw(SAMPLES[3])
    raw["body"]["pois"] = raw["body"]["pois"] * 513
    assert _reason(msgpack.packb(raw)) == "bad_field"


def test_a_plan_out_of_bounds_is_refused_with_its_field_named():
    bad = Traffic(
        t_s=12.0,
        drone_id="photographer-1",
        others=(
            TrafficEntry(
                "photographer-3",
                (1.0, 2.0, 3.0),
                (0.5, 0.0, 0.0),
                11.5,
                PlannedPath(11.0, 0.25, ((0.9, 2.0, 3.0), (1.0e6, 2.0, 3.0))),
            ),
        ),
    )
    with pytest.raises(DecodeError, match=r"others\[0\].plan.points_W\[1\]"):
        decode(encode(bad))


def test_a_bad_id_among_those_given_way_to_is_refused_with_its_field_named():
    raw = _raw(SAMPLES[2])
    raw["body"]["giving_way_to"] = ["photographer-1", "no such drone!"]
    with pytest.raises(DecodeError, match=r"giving_way_to\[1\]"):
        decode(msgpack.packb(raw))
