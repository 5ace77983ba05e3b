"""The words and id formats the messages use: what each string field may say (pure constants).

Kept apart from protocol/messages.py, which imports them all (import them from either).
"""

DRONE_ID_PATTERN = r"^(explorer|photographer)-[0-9]{1,3}$"
RUN_PATTERN = r"^[A-Za-z0-9_-]{1,48}$"
MSG_ID_PATTERN = r"^[A-Za-z0-9_./:-]{1,96}$"

ROLES = ("explorer", "photographer")
# What a drone is doing, as reported in its status (latest value wins).
ACTIVITIES = (
    "boot",
    "on_ground",
    "taking_off",
    "idle",
    "planning",  # a photographer hovering while its SCP plans are computed
    "exploring",
    "to_cluster",
    "in_cluster",
    "returning",
    "landing",
    "landed",
    "fault",
)
# Phases a drone reports: "takeoff" once (assignment id "<id>-flight"); photographers per
# assignment; explorers for their coverage ("exploring", "returning", then "completed" once
# landed at home).
PHASES = ("accepted", "to_cluster", "in_cluster", "returning", "completed", "failed", "exploring", "takeoff")
COMMANDS = ("land",)  # the GCS winds a mission up with it; both roles carry it out
MISSION_STATES = ("waiting", "running", "ending", "ended")
VERDICTS = ("approved", "delay", "replan")  # the GCS's answers to a FlightPlan (gcs/deconfliction.py)
