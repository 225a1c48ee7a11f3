"""The Plan: what a solve produces, as JSON/CSV (fields in docs/plan_schema.md) and back."""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from .io import atomic_write_text, json_clean
from .model.dynamics import ROTOR_GROUPS, STATE_NAMES, electrical_fields, horizontal_speed_m_s, transition_efficiency

SCHEMA = "evtol-transition/plan/1"
PAPER_TABLE_4 = {"efficiency": 0.2467, "energy_j": 16.18e6, "duration_s": 13.49, "final_x_m": 356.0,
                 "max_theta_rad": 0.1}


class PlanFileError(ValueError):
    pass


@dataclass(frozen=True)
class Plan:
    """A planned transition (fields in docs/plan_schema.md): what a solve produces, what a plan
    file holds and what TransitionPlan carries. Series are lists at the plan's points
    ``time_s``; dicts of series are keyed by state name (STATE_NAMES) or rotor group
    (ROTOR_GROUPS). A plan file needs ``duration_s`` and ``control_points`` (the splines a
    simulator flies); a solve fills every field. ``start_time_s``: where a re-plan takes over
    on the first plan's clock (0 for the first plan)."""
    duration_s: float
    control_points: dict
    time_s: list = field(default_factory=list)
    states: dict = field(default_factory=dict)
    energy_j: float | None = None
    efficiency: float | None = None
    objective: str = "energy_j"
    electrical_energy_j: float | None = None
    electrical_efficiency: float | None = None
    final_speed_m_s: float | None = None
    success: bool = True
    start_time_s: float = 0.0
    solver: dict = field(default_factory=dict)
    regularization: dict = field(default_factory=dict)
    transcription: str | None = None
    rotor_model: str | None = None
    intervals: int | None = None
    rotor_speed_rad_s: dict = field(default_factory=dict)
    power_w: dict = field(default_factory=dict)
    alpha_rad: list = field(default_factory=list)
    lift_n: list = field(default_factory=list)
    elevator_rad: list | None = None
    elevator_control_points_rad: list | None = None
    request: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    pitch_authority: dict | None = None
    schema: str = SCHEMA

    def to_dict(self) -> dict:
        """The plan file's JSON object; fields without a value (no tail: no elevator; no
        pitch-authority analysis) are left out."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    @classmethod
    def from_dict(cls, data: dict, source: str = "plan") -> "Plan":
        """The plan of a JSON object; a missing required field or an unknown one is refused by name."""
        if not isinstance(data, dict):
            raise PlanFileError(f"{source}: not a plan (a JSON object is expected)")
        known = {f.name for f in fields(cls)}
        for key in ("duration_s", "control_points"):
            if key not in data:
                raise PlanFileError(f"{source}: missing field '{key}'")
        unknown = sorted(set(data) - known)
        if unknown:
            raise PlanFileError(f"{source}: unknown field '{unknown[0]}' (the fields are in docs/plan_schema.md)")
        groups = data["control_points"]
        if not isinstance(groups, dict) or set(groups) != set(ROTOR_GROUPS):
            raise PlanFileError(f"{source}: field 'control_points' needs the groups {list(ROTOR_GROUPS)}")
        return cls(**data)


def plan_from_solution(solution, aircraft) -> Plan:
    s = solution
    final = s.states[-1]
    eff = float(transition_efficiency(s.request.mass_kg, aircraft.gravity_m_s2, s.states[0], final, s.energy_j))
    elevator = ({} if s.elevator_rad is None else
                {"elevator_rad": np.asarray(s.elevator_rad).ravel().tolist(),
                 "elevator_control_points_rad": np.asarray(s.elevator_control_points_rad).ravel().tolist()})
    return Plan(
        energy_j=s.energy_j,
        duration_s=s.duration_s,
        efficiency=eff,
        **electrical_fields(aircraft, s.request.mass_kg, s.states, s.electrical_energy_j),
        final_speed_m_s=float(horizontal_speed_m_s(final[0], final[1], final[2])),
        success=s.success,
        solver={"status": s.status, "iterations": s.iterations,
                "wall_time_s": s.build_time_s + s.solve_time_s,
                "build_time_s": s.build_time_s, "solve_time_s": s.solve_time_s,
                "attempts": list(s.attempts or [])},
        # the objective is E + R; E (energy_j) never includes R (docs/model.md)
        regularization={**s.regularization.to_dict(), "value_j": s.regularization_j,
                        "relative_to_energy": s.regularization_j / s.energy_j if s.energy_j else None},
        transcription=s.request.transcription,
        rotor_model=s.rotor_model,
        intervals=s.request.intervals,
        control_points={g: s.control_points_rad_s[i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        time_s=s.time_s.tolist(),
        states={name: s.states[:, i].tolist() for i, name in enumerate(STATE_NAMES)},
        rotor_speed_rad_s={g: s.rotor_speed_rad_s[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        power_w={g: s.power_w[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        alpha_rad=np.asarray(s.alpha_rad).ravel().tolist(),
        lift_n=np.asarray(s.lift_n).ravel().tolist(),
        **elevator,
        request=asdict(s.request),
        config={"name": aircraft.name, "source": aircraft.source, "mass_kg": s.request.mass_kg,
                "lift_rotor_diameter_m": s.request.lift_rotor_diameter_m,
                "cruise_rotor_diameter_m": s.request.cruise_rotor_diameter_m,
                "altitude_m": s.request.altitude_m,
                "limits": asdict(aircraft.limits)},
    )


def write_plan(plan: Plan, path) -> None:
    """The plan file (JSON, written atomically)."""
    atomic_write_text(path, json.dumps(json_clean(plan.to_dict()), indent=1))


def write_csv(plan: Plan, path):
    elevator = plan.elevator_rad
    header = ["time_s", *STATE_NAMES, *[f"{g}_rad_s" for g in ROTOR_GROUPS], *[f"{g}_power_w" for g in ROTOR_GROUPS],
              "alpha_rad", "lift_n", *(["elevator_rad"] if elevator is not None else [])]
    rows = []
    for k, t in enumerate(plan.time_s):
        rows.append([t, *[plan.states[n][k] for n in STATE_NAMES],
                     *[plan.rotor_speed_rad_s[g][k] for g in ROTOR_GROUPS],
                     *[plan.power_w[g][k] for g in ROTOR_GROUPS],
                     plan.alpha_rad[k] if k < len(plan.alpha_rad) else "",
                     plan.lift_n[k] if k < len(plan.lift_n) else "",
                     *([elevator[k]] if elevator is not None else [])])
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def read_plan(path) -> Plan:
    path = Path(path)
    if not path.exists():
        raise PlanFileError(f"{path}: file not found")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{path}: not a plan JSON file ({exc})") from exc
    return Plan.from_dict(data, str(path))


def read_control_csv(path):
    """A control history: columns time_s, lift_front_rad_s, lift_rear_rad_s, cruise_rad_s."""
    path = Path(path)
    if not path.exists():
        raise PlanFileError(f"{path}: file not found")
    with open(path) as fh:
        reader = csv.DictReader(fh)
        need = ["time_s", "lift_front_rad_s", "lift_rear_rad_s", "cruise_rad_s"]
        missing = [c for c in need if c not in (reader.fieldnames or [])]
        if missing:
            raise PlanFileError(f"{path}: missing column(s) {missing}; expected {need}")
        data = []
        for i, row in enumerate(reader, 2):
            try:
                values = [float(row[c]) for c in need]
            except (TypeError, ValueError):
                raise PlanFileError(f"{path}:{i}: non-numeric value in {need}")
            if not all(math.isfinite(v) for v in values) or min(values[1:]) < 0:
                raise PlanFileError(f"{path}:{i}: speeds must be finite and ≥ 0")
            data.append(values)
    data = np.array(data)
    if len(data) < 2 or np.any(np.diff(data[:, 0]) <= 0):
        raise PlanFileError(f"{path}: needs ≥ 2 rows with strictly increasing time_s")
    return data[:, 0], data[:, 1:]
