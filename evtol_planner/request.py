"""What a user asks the planner for, and its validation. Neutral: no CasADi, so the CLI and the
ROS message conversion can check a request without loading the optimizer."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .model.pitch import elevator_limit_rad

# collocation: Hermite–Simpson (separated form, 4th order); trapezoidal: 2nd order, kept for
# comparison; paper: the paper's explicit-midpoint march
TRANSCRIPTIONS = ("collocation", "trapezoidal", "paper")
DEFAULT_INTERVALS = {"collocation": 60, "trapezoidal": 60, "paper": 30}
CONTROL_POINTS_RANGE = (4, 96)
PAPER_CONTROL_POINTS = 8     # section III.D


class RequestError(ValueError):
    """A request field is out of range; the message names the field and the allowed range."""

    def __init__(self, field, value, allowed):
        self.field = field
        super().__init__(f"field '{field}' = {value!r} is outside the allowed range {allowed}")


@dataclass(frozen=True)
class PlanRequest:
    """What a user asks for. 0 / "" means "use the configured default"."""

    final_speed_m_s: float = 0.0
    altitude_m: float = 0.0
    num_control_points: int = 0
    lift_rotor_diameter_m: float = 0.0
    cruise_rotor_diameter_m: float = 0.0
    mass_kg: float = 0.0
    transcription: str = ""
    intervals: int = 0
    # the state to plan from (all 0: hover trim at the target altitude); the altitude offset
    # is from the target altitude, whose band the plan then approaches
    initial_u_m_s: float = 0.0
    initial_w_m_s: float = 0.0
    initial_theta_rad: float = 0.0
    initial_q_rad_s: float = 0.0
    initial_altitude_offset_m: float = 0.0
    # the elevator the plan starts from (None: free), so that a re-plan continues the stream
    # without a jump (an aircraft with a tail)
    initial_elevator_rad: float | None = None

    @property
    def from_hover(self) -> bool:
        return not any(getattr(self, name) for name in INITIAL_STATE_RANGES)


REQUEST_RANGES = {
    "final_speed_m_s": (1.0, 200.0),
    "altitude_m": (0.0, 5000.0),
    "num_control_points": CONTROL_POINTS_RANGE,
    "lift_rotor_diameter_m": (1.0, 10.0),
    "cruise_rotor_diameter_m": (0.5, 10.0),
    "mass_kg": (300.0, 20000.0),
    "intervals": (10, 400),
}


# signed fields: 0 is a value, not a default
INITIAL_STATE_RANGES = {
    "initial_u_m_s": (0.0, 80.0),
    "initial_w_m_s": (-15.0, 15.0),
    "initial_theta_rad": (-0.5, 0.5),
    "initial_q_rad_s": (-1.0, 1.0),
    "initial_altitude_offset_m": (-20.0, 20.0),
}


def initial_state(request: PlanRequest, aircraft):
    """[u, w, θ, q, x, h] to plan from: hover trim when the request has no initial state."""
    if request.from_hover:
        return aircraft.initial_state(request.altitude_m)
    return [request.initial_u_m_s, request.initial_w_m_s, request.initial_theta_rad, request.initial_q_rad_s,
            0.0, request.altitude_m + request.initial_altitude_offset_m]


def check_transcription(transcription: str, aircraft):
    """Raises RequestError where ``aircraft`` cannot be planned by ``transcription``: the
    paper's march carries no elevator, so an aircraft with a tail needs collocation."""
    if transcription == "paper" and elevator_limit_rad(aircraft):
        raise RequestError("transcription", transcription, "'collocation' or 'trapezoidal' for an aircraft with a "
                           "tail (the paper's march carries no elevator)")


def resolve_request(request: PlanRequest, aircraft) -> PlanRequest:
    """Validates every field and fills the defaults from ``aircraft``; raises RequestError
    naming the field."""
    values = {}
    for name, (lo, hi) in REQUEST_RANGES.items():
        value = getattr(request, name)
        integer = isinstance(lo, int)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise RequestError(name, value, f"[{lo}, {hi}] (a number)")
        if integer and float(value) != int(value):
            raise RequestError(name, value, f"[{lo}, {hi}] (an integer)")
        if not math.isfinite(value) or value < 0:
            raise RequestError(name, value, f"0 (default) or [{lo}, {hi}]")
        if value != 0 and not lo <= value <= hi:
            raise RequestError(name, value, f"0 (default) or [{lo}, {hi}]")
        values[name] = int(value) if integer else float(value)
    transcription = request.transcription or "collocation"
    if transcription not in TRANSCRIPTIONS:
        raise RequestError("transcription", request.transcription, f"one of {list(TRANSCRIPTIONS)} or empty")
    for name, (lo, hi) in INITIAL_STATE_RANGES.items():
        value = getattr(request, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not lo <= value <= hi:
            raise RequestError(name, value, f"[{lo}, {hi}]")
        values[name] = float(value)
    elevator = request.initial_elevator_rad
    limit = elevator_limit_rad(aircraft)
    if elevator is not None and (isinstance(elevator, bool) or not isinstance(elevator, (int, float))
                                 or not abs(elevator) <= limit):
        raise RequestError("initial_elevator_rad", elevator, f"None or [{-limit}, {limit}]"
                           + ("" if limit else f" ('{aircraft.name}' has no tail)"))
    check_transcription(transcription, aircraft)
    intervals = values["intervals"] or DEFAULT_INTERVALS[transcription]
    if transcription == "paper" and any(values[n] for n in INITIAL_STATE_RANGES):
        raise RequestError("transcription", transcription, "'collocation' or 'trapezoidal' when planning from a "
                           "state other than hover (the paper's march starts from hover)")
    return PlanRequest(
        **{n: values[n] for n in INITIAL_STATE_RANGES},
        initial_elevator_rad=None if elevator is None else float(elevator),
        final_speed_m_s=values["final_speed_m_s"] or aircraft.mission.final_speed_m_s,
        altitude_m=values["altitude_m"] or aircraft.mission.altitude_m,
        num_control_points=values["num_control_points"] or default_control_points(aircraft, transcription, intervals),
        lift_rotor_diameter_m=values["lift_rotor_diameter_m"] or 2 * aircraft.lift_rotor.radius_m,
        cruise_rotor_diameter_m=values["cruise_rotor_diameter_m"] or 2 * aircraft.cruise_rotor.radius_m,
        mass_kg=values["mass_kg"] or aircraft.mass_kg,
        transcription=transcription,
        intervals=intervals,
    )


def default_control_points(aircraft, transcription: str, intervals: int) -> int:
    """The config's spline size (``mission.control_points``), at most one knot per interval (more
    knots than intervals add freedom the transcription cannot see); the paper's march keeps the
    paper's 8 knots, as the paper solved it."""
    if transcription == "paper":
        return PAPER_CONTROL_POINTS
    return max(CONTROL_POINTS_RANGE[0], min(aircraft.mission.control_points, intervals))
