"""The autopilot process at the MAVLink level, with a bare pymavlink ground station.

The ground station listens on a port it bound itself and the autopilot is started with
`--mavlink-port` of that port: the PX4 convention outside clients use, with no port chosen by a
bind that is let go. Timing is judged on the autopilot's own sim clock (its time fields, its
TIMESYNC replies, its logged events), never on the wall time of two busy processes.
"""

import math
import time

import numpy as np
import pytest

from protocol.clock import SimClock
from sim.autopilot.launch import StandaloneAutopilot

from autopilot_rawlink import PX4_LOITER, PX4_OFFBOARD, RawLink, custom_mode, mavlink

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def link_and_ap():
    link = RawLink.listening(sysid=3)
    try:
        with StandaloneAutopilot(link.port, sysid=3) as ap:
            assert link.heartbeat(5.0) is not None, ap.stderr_text()
            link.send_heartbeat()  # lets the autopilot learn our address too
            yield link, ap
            assert ap.stop() == 0
            assert "Traceback" not in ap.stderr_text(), ap.stderr_text()
    finally:
        link.close()


def test_heartbeat_identifies_a_px4_quadrotor(link_and_ap):
    link, _ = link_and_ap
    hb = link.heartbeat()
    assert hb.get_srcSystem() == 3 and hb.get_srcComponent() == 1
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == custom_mode(*PX4_LOITER)


def test_telemetry_streams_and_health_bits(link_and_ap):
    link, _ = link_and_ap
    for kind in (
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "EXTENDED_SYS_STATE",
        "SYS_STATUS",
        "BATTERY_STATUS",
        "GPS_RAW_INT",
        "HOME_POSITION",
    ):
        assert link.recv(kind, 3.0) is not None, kind
    st = link.recv("SYS_STATUS")
    need = (
        mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
        | mavlink.MAV_SYS_STATUS_SENSOR_GPS
        | mavlink.MAV_SYS_STATUS_PREARM_CHECK
    )
    for field in (
        "onboard_control_sensors_present",
        "onboard_control_sensors_enabled",
        "onboard_control_sensors_health",
    ):
        assert getattr(st, field) & need == need
    assert link.recv("GPS_RAW_INT").fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
    assert link.recv("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    # Fast streams at ~50 Hz, judged on the autopilot's own timestamps (sim = wall at speed 1) by
    # the median spacing: a scheduler stall of either process delays a few messages, not the median.
    stamps_ms = []
    while len(stamps_ms) < 41:
        msg = link.recv("LOCAL_POSITION_NED", 2.0)
        assert msg is not None, "the position stream stopped"
        stamps_ms.append(msg.time_boot_ms)
    median_ms = float(np.median(np.diff(stamps_ms)))
    assert 1000.0 / 65.0 <= median_ms <= 1000.0 / 35.0, stamps_ms


def test_unsupported_command_is_acked_unsupported(link_and_ap):
    link, _ = link_and_ap
    ack = link.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 0, 0, 10)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    ack = link.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ver = link.recv("AUTOPILOT_VERSION")
    assert ver.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    ack = link.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert link.recv("HOME_POSITION") is not None


def test_offboard_needs_a_fresh_setpoint(link_and_ap):
    link, ap = link_and_ap
    ack = link.set_mode(*PX4_OFFBOARD)
    assert ack.result == mavlink.MAV_RESULT_DENIED  # never had a setpoint
    link.setpoint_position_ned(0, 0, -2)
    t_sent = link.sim_time_s()  # the setpoint was handled at this sim time or before
    # The stimulus: let the setpoint age 0.8 s of the autopilot's own time (limit 0.5 s).
    assert link.recv("ATTITUDE", 5.0, lambda m: m.time_boot_ms >= 1000.0 * (t_sent + 0.8)) is not None
    ack = link.set_mode(*PX4_OFFBOARD)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert link.heartbeat().custom_mode == custom_mode(*PX4_LOITER)
    t_before = link.sim_time_s()  # the next setpoint is handled at this sim time or later
    link.setpoint_position_ned(0, 0, -2)
    ack = link.set_mode(*PX4_OFFBOARD)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    # The heartbeat goes out with the ack (same loop iteration), not at the next 1 Hz one, which
    # would come ~50 position messages later: counted in the stream, so a busy host cannot fake it.
    hb, positions_before = link.recv_counting(
        "HEARTBEAT", "LOCAL_POSITION_NED", 3.0, lambda m: m.custom_mode == custom_mode(*PX4_OFFBOARD)
    )
    assert hb is not None and positions_before <= 2, positions_before
    t_after = link.sim_time_s()  # ... and at this sim time or before
    # No more setpoints: back to hold COM_OF_LOSS_T = 1 s of sim time after the last one, by the
    # autopilot's own log of the failsafe (sim time, 10 ms resolution).
    assert link.recv("HEARTBEAT", 5.0, lambda m: m.custom_mode == custom_mode(*PX4_LOITER)) is not None
    (t_hold,) = ap.event_times(r"offboard setpoints lost")
    assert t_before + 1.0 - 0.02 <= t_hold <= t_after + 1.0 + 0.02, (t_before, t_hold, t_after)


def test_arm_takeoff_with_param_altitude(link_and_ap):
    link, _ = link_and_ap
    link.conn.mav.param_set_send(3, 1, b"MIS_TAKEOFF_ALT", 4.0, mavlink.MAV_PARAM_TYPE_REAL32)
    pv = link.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert pv.param_value == pytest.approx(4.0)
    assert link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    hb = link.recv("HEARTBEAT", 1.0, lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None
    ack = link.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert link.recv("HEARTBEAT", 1.0, lambda m: m.custom_mode == custom_mode(4, 2)) is not None
    assert link.recv("HEARTBEAT", 10.0, lambda m: m.custom_mode == custom_mode(*PX4_LOITER)) is not None
    pos = link.recv("LOCAL_POSITION_NED")
    assert pos.z == pytest.approx(-4.0, abs=0.15)
    assert link.recv("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    ack = link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert ack.result == mavlink.MAV_RESULT_DENIED  # in the air


def test_params_read_list_and_range_checks(link_and_ap):
    link, _ = link_and_ap
    link.conn.mav.param_request_read_send(3, 1, b"MIS_TAKEOFF_ALT", -1)
    pv = link.recv("PARAM_VALUE", 2.0)
    assert pv.param_id == "MIS_TAKEOFF_ALT" and pv.param_value == pytest.approx(2.5)
    count = pv.param_count
    link.conn.mav.param_request_list_send(3, 1)
    names = set()
    deadline = time.monotonic() + 3.0
    while len(names) < count and time.monotonic() < deadline:
        m = link.recv("PARAM_VALUE", 0.5)
        if m is not None:
            names.add(m.param_id)
    assert len(names) == count and "COM_OF_LOSS_T" in names
    # Out of range: refused, the reply carries the unchanged value.
    link.conn.mav.param_set_send(3, 1, b"MIS_TAKEOFF_ALT", 1000.0, mavlink.MAV_PARAM_TYPE_REAL32)
    pv = link.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert pv.param_value == pytest.approx(2.5)


def test_malformed_packets_are_ignored(link_and_ap):
    link, ap = link_and_ap
    link.raw(b"\xfd\x09garbage-not-mavlink" * 3)
    link.raw(b"\x00" * 300)
    # A valid frame with a broken checksum.
    good = link.conn.mav.command_long_encode(3, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(link.conn.mav)
    for _ in range(5):  # the same broken packet five times: logged once, counted five times
        link.raw(good[:-2] + bytes([good[-2] ^ 0xFF, good[-1]]))
    # An unexpected message and a setpoint in an unsupported frame.
    link.conn.mav.set_attitude_target_send(0, 3, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.5)
    link.conn.mav.set_position_target_local_ned_send(
        0, 3, 1, mavlink.MAV_FRAME_BODY_NED, 0x09F8, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    link.sim_time_s()  # answered after everything above was handled (one socket, in order)
    assert ap.proc.poll() is None
    hb = link.heartbeat()
    assert hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # not armed
    assert link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    ap.stop()
    err = ap.stderr_text()
    crc_lines = [line for line in err.splitlines() if "malformed MAVLink" in line and "CRC" in line]
    assert len(crc_lines) == 1, err
    assert "ignoring unexpected SET_ATTITUDE_TARGET" in err and "frame 8 unsupported" in err


def test_time_fields_follow_the_sim_clock():
    speed = 5.0
    clock = SimClock(epoch_wall_s=time.time(), speed=speed)
    link = RawLink.listening(sysid=3)
    try:
        with StandaloneAutopilot(link.port, sysid=3, speed=speed, epoch_wall_s=clock.epoch_wall_s) as ap:
            assert link.heartbeat(5.0) is not None, ap.stderr_text()
            lags_s = []
            for _ in range(15):
                link.drain()  # a fresh message: sent just before it is read
                msg = link.recv("ATTITUDE", 2.0)
                assert msg is not None
                lags_s.append(clock.now_s() - msg.time_boot_ms / 1000.0)
            assert ap.stop() == 0
    finally:
        link.close()
    # Never ahead of the shared sim clock, and on it but for link and reading delays (the median
    # shrugs off a stall). A wall-time field would lag (speed - 1) x the seconds since start: >= 4 s.
    assert min(lags_s) >= -0.01, lags_s
    assert float(np.median(lags_s)) <= 0.25, lags_s
