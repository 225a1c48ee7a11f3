"""What a user asks the planner for, and its validation. Neutral: no CasADi, so the CLI and the
ROS message conversion can check a request without loading the optimizer."""
from __future__ import annotations

import math
from dataclasses import dataclass

# collocation: Hermite–Simpson (separated form, 4th order); trapezoidal: 2nd order, kept for
# comparison; paper: the paper's explicit-midpoint march
TRANSCRIPTIONS = ("collocation", "trapezoidal", "paper")
DEFAULT_INTERVALS = {"collocation": 60, "trapezoidal": 60, "paper": 30}
DEFAULT_CONTROL_POINTS = 8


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


REQUEST_RANGES = {
    "final_speed_m_s": (1.0, 200.0),
    "altitude_m": (0.0, 5000.0),
    "num_control_points": (4, 24),
    "lift_rotor_diameter_m": (1.0, 10.0),
    "cruise_rotor_diameter_m": (0.5, 10.0),
    "mass_kg": (300.0, 20000.0),
    "intervals": (10, 400),
}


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
    return PlanRequest(
        final_speed_m_s=values["final_speed_m_s"] or aircraft.mission.final_speed_m_s,
        altitude_m=values["altitude_m"] or aircraft.mission.altitude_m,
        num_control_points=values["num_control_points"] or DEFAULT_CONTROL_POINTS,
        lift_rotor_diameter_m=values["lift_rotor_diameter_m"] or 2 * aircraft.lift_rotor.radius_m,
        cruise_rotor_diameter_m=values["cruise_rotor_diameter_m"] or 2 * aircraft.cruise_rotor.radius_m,
        mass_kg=values["mass_kg"] or aircraft.mass_kg,
        transcription=transcription,
        intervals=values["intervals"] or DEFAULT_INTERVALS[transcription],
    )
