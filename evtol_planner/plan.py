"""The Plan: what a solve produces, as JSON/CSV (fields in docs/plan_schema.md) and back."""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .io import atomic_write_text
from .model.dynamics import ROTOR_GROUPS, STATE_NAMES, electrical_fields, horizontal_speed_m_s, transition_efficiency

PAPER_TABLE_4 = {"efficiency": 0.2467, "energy_j": 16.18e6, "duration_s": 13.49, "final_x_m": 356.0,
                 "max_theta_rad": 0.1}


def plan_from_solution(solution, aircraft) -> dict:
    s = solution
    final = s.states[-1]
    eff = float(transition_efficiency(s.request.mass_kg, aircraft.gravity_m_s2, s.states[0], final, s.energy_j))
    return {
        "schema": "evtol-transition/plan/1",
        "energy_j": s.energy_j,
        "duration_s": s.duration_s,
        "efficiency": eff,
        **electrical_fields(aircraft, s.request.mass_kg, s.states, s.electrical_energy_j),
        "final_speed_m_s": float(horizontal_speed_m_s(final[0], final[1], final[2])),
        "success": s.success,
        "solver": {"status": s.status, "iterations": s.iterations,
                   "wall_time_s": s.build_time_s + s.solve_time_s,
                   "build_time_s": s.build_time_s, "solve_time_s": s.solve_time_s,
                   "attempts": list(s.attempts or [])},
        # the objective is E + R; E (energy_j) never includes R (docs/model.md)
        "regularization": {**s.regularization.to_dict(), "value_j": s.regularization_j,
                           "relative_to_energy": s.regularization_j / s.energy_j if s.energy_j else None},
        "transcription": s.request.transcription,
        "rotor_model": s.rotor_model,
        "intervals": s.request.intervals,
        "control_points": {g: s.control_points_rad_s[i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        "time_s": s.time_s.tolist(),
        "states": {name: s.states[:, i].tolist() for i, name in enumerate(STATE_NAMES)},
        "rotor_speed_rad_s": {g: s.rotor_speed_rad_s[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        "power_w": {g: s.power_w[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        "alpha_rad": np.asarray(s.alpha_rad).ravel().tolist(),
        "lift_n": np.asarray(s.lift_n).ravel().tolist(),
        **elevator_fields(s),
        "request": asdict(s.request),
        "config": {"name": aircraft.name, "source": aircraft.source, "mass_kg": s.request.mass_kg,
                   "lift_rotor_diameter_m": s.request.lift_rotor_diameter_m,
                   "cruise_rotor_diameter_m": s.request.cruise_rotor_diameter_m,
                   "altitude_m": s.request.altitude_m,
                   "limits": asdict(aircraft.limits)},
    }


def elevator_fields(solution) -> dict:
    """With a tail: ``elevator_rad`` at the plan's points and its control points
    ``elevator_control_points_rad`` (same knots as the rotors'); nothing without one."""
    if solution.elevator_rad is None:
        return {}
    return {"elevator_rad": np.asarray(solution.elevator_rad).ravel().tolist(),
            "elevator_control_points_rad": np.asarray(solution.elevator_control_points_rad).ravel().tolist()}


def write_csv(plan: dict, path):
    elevator = plan.get("elevator_rad")
    header = ["time_s", *STATE_NAMES, *[f"{g}_rad_s" for g in ROTOR_GROUPS], *[f"{g}_power_w" for g in ROTOR_GROUPS],
              "alpha_rad", "lift_n", *(["elevator_rad"] if elevator is not None else [])]
    rows = []
    for k, t in enumerate(plan["time_s"]):
        rows.append([t, *[plan["states"][n][k] for n in STATE_NAMES],
                     *[plan["rotor_speed_rad_s"][g][k] for g in ROTOR_GROUPS],
                     *[plan["power_w"][g][k] for g in ROTOR_GROUPS],
                     plan["alpha_rad"][k] if k < len(plan["alpha_rad"]) else "",
                     plan["lift_n"][k] if k < len(plan["lift_n"]) else "",
                     *([elevator[k]] if elevator is not None else [])])
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


class PlanFileError(ValueError):
    pass


def read_plan(path) -> dict:
    path = Path(path)
    if not path.exists():
        raise PlanFileError(f"{path}: file not found")
    try:
        plan = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{path}: not a plan JSON file ({exc})") from exc
    for key in ("duration_s", "control_points"):
        if key not in plan:
            raise PlanFileError(f"{path}: missing field '{key}'")
    return plan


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
