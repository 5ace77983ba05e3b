"""Key expressions, the only place a key string is assembled.

Every key of a run lives under `flocksight/<run>/`, so parallel runs never cross. Drone <-> GCS
traffic is split into four sides that only the relay joins, under range and line of sight:
drones publish on `up/<id>/<topic>` and listen on `down/<id>/<topic>`; the GCS listens on
`gcs/in/<id>/<topic>` and publishes on `gcs/out/<id>/<topic>`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from protocol.errors import ConfigError
from protocol.vocabulary import RUN_PATTERN

# Topics on the drone <-> GCS link.
STATUS = "status"
DETECTIONS = "detections"
PROGRESS = "progress"
PHOTO = "photo"
ACK = "ack"
ASSIGNMENT = "assignment"
COMMAND = "command"
TRAFFIC = "traffic"
FLIGHT_PLAN = "flight_plan"
PLAN_VERDICT = "plan_verdict"


@dataclass(frozen=True, slots=True)
class RunNamespace:
    run: str

    def __post_init__(self) -> None:
        if not re.fullmatch(RUN_PATTERN, self.run):
            raise ConfigError(f"run: {self.run!r} must be 1-48 letters, digits, '_' or '-'")

    @property
    def root(self) -> str:
        return f"flocksight/{self.run}"


def clock(ns: RunNamespace) -> str:
    return f"{ns.root}/clock"


def lockstep_tick(ns: RunNamespace) -> str:
    return f"{ns.root}/lockstep/tick"


def lockstep_done(ns: RunNamespace, name: str) -> str:
    return f"{ns.root}/lockstep/done/{name}"


def lockstep_member(ns: RunNamespace, name: str) -> str:
    """Liveliness token of a lockstep participant (its presence; gone when it exits or dies)."""
    return f"{ns.root}/lockstep/member/{name}"


def truth(ns: RunNamespace, drone_id: str) -> str:
    return f"{ns.root}/sim/truth/{drone_id}"


def sensor_detections(ns: RunNamespace, drone_id: str) -> str:
    return f"{ns.root}/sim/sensors/{drone_id}/detections"


def camera_capture(ns: RunNamespace, drone_id: str) -> str:
    return f"{ns.root}/sim/camera/{drone_id}/capture"


def camera_photo(ns: RunNamespace, drone_id: str) -> str:
    return f"{ns.root}/sim/camera/{drone_id}/photo"


def relay_stats(ns: RunNamespace) -> str:
    return f"{ns.root}/sim/relay/stats"


def up(ns: RunNamespace, drone_id: str, topic: str) -> str:
    return f"{ns.root}/up/{drone_id}/{topic}"


def down(ns: RunNamespace, drone_id: str, topic: str) -> str:
    return f"{ns.root}/down/{drone_id}/{topic}"


def gcs_in(ns: RunNamespace, drone_id: str, topic: str) -> str:
    return f"{ns.root}/gcs/in/{drone_id}/{topic}"


def gcs_out(ns: RunNamespace, drone_id: str, topic: str) -> str:
    return f"{ns.root}/gcs/out/{drone_id}/{topic}"


def ready(ns: RunNamespace, drone_id: str) -> str:
    return f"{ns.root}/ready/{drone_id}"


def gcs_status(ns: RunNamespace) -> str:
    return f"{ns.root}/gcs/status"


def split_link_key(ns: RunNamespace, key: str) -> tuple[str, str, str] | None:
    """(side, drone_id, topic) of a link key such as `.../up/explorer-1/status`, else None.

    side is one of "up", "down", "gcs/in", "gcs/out"; topic may contain '/'.
    """
    prefix = ns.root + "/"
    if not key.startswith(prefix):
        return None
    rest = key[len(prefix) :]
    for side in ("gcs/in", "gcs/out", "up", "down"):
        if rest.startswith(side + "/"):
            parts = rest[len(side) + 1 :].split("/", 1)
            if len(parts) == 2 and parts[0] and parts[1]:
                return side, parts[0], parts[1]
            return None
    return None


def last_segment(key: str) -> str:
    """The last chunk of a key, e.g. the drone id of `.../sim/truth/explorer-1`."""
    return key.rsplit("/", 1)[-1]
