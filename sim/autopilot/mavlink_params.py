"""The parameter protocol: PARAM_REQUEST_READ, PARAM_REQUEST_LIST and PARAM_SET, answered with
PARAM_VALUE from the core's `ParamStore`. Integers travel bytewise in the float field, as PX4 does
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)."""

from __future__ import annotations

import logging
import struct

from sim.autopilot.core import AutopilotCore
from sim.autopilot.mavlink_link import MavlinkLink
from sim.autopilot.params import PARAM_SPECS, ParamType


def _bytewise_from_int(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _int_from_bytewise(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", float(value)))[0]


class ParamService:
    """Answers the parameter messages addressed to one vehicle (the server checks the target)."""

    def __init__(self, core: AutopilotCore, link: MavlinkLink, logger: logging.LoggerAdapter | logging.Logger) -> None:
        self.core = core
        self.link = link
        self.mav = link.mav
        self.log = logger

    def _send_param(self, name: str) -> None:
        store = self.core.params
        spec = store.spec(name)
        assert spec is not None, f"{name} is a known parameter"  # callers pass names they looked up
        value = store.get(name)
        wire = _bytewise_from_int(int(value)) if spec.type is ParamType.INT32 else value
        self.mav.param_value_send(name.encode("ascii"), wire, spec.type.value, len(store), store.index(name))

    def on_request_read(self, msg) -> None:
        store = self.core.params
        name = msg.param_id
        if msg.param_index >= 0:
            spec = store.by_index(msg.param_index)
            name = spec.name if spec else None
        if not name or store.spec(name) is None:
            self.link.log_once(
                f"unknown_param:{msg.param_id}",
                logging.DEBUG,
                f"unknown parameter {msg.param_id!r} / index {msg.param_index}",
            )
            return
        self._send_param(name)

    def on_request_list(self, msg) -> None:
        for spec in PARAM_SPECS:
            self._send_param(spec.name)

    def on_set(self, msg) -> None:
        store = self.core.params
        spec = store.spec(msg.param_id)
        if spec is None:
            self.link.log_once(
                f"unknown_param:{msg.param_id}", logging.INFO, f"PARAM_SET of unknown parameter {msg.param_id!r}"
            )
            return
        value = float(_int_from_bytewise(msg.param_value)) if spec.type is ParamType.INT32 else float(msg.param_value)
        if store.set(spec.name, value):
            self.log.info("param %s = %g", spec.name, value)
        else:
            self.log.warning("param %s: %g refused (range [%g, %g])", spec.name, value, spec.min, spec.max)
        self._send_param(spec.name)  # the current value either way
