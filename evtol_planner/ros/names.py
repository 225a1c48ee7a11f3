"""The ROS names of the project's interfaces, relative (no leading '/'), so that they resolve
in the node's namespace: ``planner/latest_plan`` is ``/planner/latest_plan`` at the root and
``/ac1/planner/latest_plan`` under ``--ros-args -r __ns:=/ac1``. One aircraft is one namespace
(``evtol-planner run --namespace NS``). ``/diagnostics`` and ``/clock`` stay absolute, as ROS
tools expect; run remaps ``/clock`` into the aircraft's namespace."""
from __future__ import annotations

import re

PLAN_ACTION = "planner/plan_transition"
PLAN_SERVICE = "planner/plan"
LATEST_PLAN = "planner/latest_plan"          # the latched TransitionPlan (transient local)
ROTOR_SETPOINTS = "planner/rotor_setpoints"
EXECUTE_SERVICE = "planner/execute"
PLAN_FEEDBACK = "planner/plan_transition/_action/feedback"
SIM_STATE = "sim/state"
SIM_ROTORS = "sim/rotors"
SIM_ODOM = "sim/odom"
SIM_DISTURBANCE = "sim/disturbance"          # latched
SIM_RESET = "sim/reset"
SIM_SET_DISTURBANCE = "sim/set_disturbance"
DIAGNOSTICS = "/diagnostics"
RECORDER_NODE = "recorder"                   # the recorder's node name (its subscriptions are not a sim's)
CLOCK = "/clock"                             # the sim's rosgraph_msgs/Clock (remapped per aircraft by run)
# frames after REP-103/105: the local origin, and the body in FLU axes (AircraftState keeps the
# paper's body axes x forward, z down for u, w, q: frame BODY_FRD_FRAME)
ODOM_FRAME = "odom"
BODY_FRAME = "base_link"
BODY_FRD_FRAME = "base_link_frd"

TOPICS = (LATEST_PLAN, ROTOR_SETPOINTS, SIM_STATE, SIM_ROTORS, SIM_ODOM, SIM_DISTURBANCE, PLAN_FEEDBACK)
_NAMESPACE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


def base_name(topic: str) -> str:
    """The project name a resolved topic ends with (``/ac1/sim/state`` → ``sim/state``), or
    the topic itself when it is none of them: how readers of a recording find a topic under
    any namespace."""
    for name in TOPICS:
        if topic == "/" + name or topic.endswith("/" + name):
            return name
    return topic


def check_namespace(value: str) -> str:
    """A ROS namespace: '/' or '/'-separated tokens of letters, digits and '_' not starting
    with a digit; raises ValueError naming the field."""
    if value != "/" and not _NAMESPACE.match(value or ""):
        raise ValueError(f"field 'namespace' = {value!r} is not a ROS namespace: '/' followed by tokens of "
                         "letters, digits and '_' (not starting with a digit), e.g. /ac1")
    return value
