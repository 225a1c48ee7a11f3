"""Plan dict ↔ evtol_msgs messages (used only by the nodes)."""
from __future__ import annotations

from evtol_msgs.msg import TransitionPlan

from .model.dynamics import ROTOR_GROUPS, STATE_NAMES
from .request import PlanRequest


def request_from_msg(goal) -> PlanRequest:
    return PlanRequest(final_speed_m_s=goal.final_speed_m_s, altitude_m=goal.altitude_m,
                       num_control_points=goal.num_control_points, lift_rotor_diameter_m=goal.lift_rotor_diameter_m,
                       cruise_rotor_diameter_m=goal.cruise_rotor_diameter_m, mass_kg=goal.mass_kg,
                       transcription=goal.transcription)


def plan_to_msg(plan: dict, stamp=None) -> TransitionPlan:
    msg = TransitionPlan()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = "earth"
    msg.status = plan["solver"]["status"]
    msg.success = bool(plan["success"])
    msg.energy_j, msg.duration_s = float(plan["energy_j"]), float(plan["duration_s"])
    msg.efficiency, msg.final_speed_m_s = float(plan["efficiency"]), float(plan["final_speed_m_s"])
    msg.mass_kg = float(plan["config"]["mass_kg"])
    msg.iterations = int(plan["solver"]["iterations"])
    msg.wall_time_s = float(plan["solver"]["wall_time_s"])
    msg.transcription = plan["transcription"]
    msg.time_s = [float(v) for v in plan["time_s"]]
    for name in STATE_NAMES:
        setattr(msg, name, [float(v) for v in plan["states"][name]])
    msg.alpha_rad = [float(v) for v in plan["alpha_rad"]]
    msg.lift_n = [float(v) for v in plan["lift_n"]]
    for g in ROTOR_GROUPS:
        setattr(msg, f"{g}_rad_s", [float(v) for v in plan["rotor_speed_rad_s"][g]])
        setattr(msg, f"{g}_power_w", [float(v) for v in plan["power_w"][g]])
        setattr(msg, f"{g}_control_points_rad_s", [float(v) for v in plan["control_points"][g]])
    n = len(plan["control_points"]["cruise"])
    msg.control_time_s = [plan["duration_s"] * j / (n - 1) for j in range(n)]
    return msg


def plan_from_msg(msg: TransitionPlan) -> dict:
    return {"duration_s": msg.duration_s, "energy_j": msg.energy_j, "final_speed_m_s": msg.final_speed_m_s,
            "control_points": {g: list(getattr(msg, f"{g}_control_points_rad_s")) for g in ROTOR_GROUPS},
            "time_s": list(msg.time_s), "states": {n: list(getattr(msg, n)) for n in STATE_NAMES},
            "rotor_speed_rad_s": {g: list(getattr(msg, f"{g}_rad_s")) for g in ROTOR_GROUPS}}
