"""Plan dict ↔ evtol_msgs messages (used only by the nodes)."""
from __future__ import annotations

from evtol_msgs.msg import TransitionPlan

from evtol_planner.ros import names
from evtol_planner.model.dynamics import ROTOR_GROUPS, STATE_NAMES
from evtol_planner.plan import Plan
from evtol_planner.request import PlanRequest, RequestError


INITIAL_FIELDS = ("initial_u_m_s", "initial_w_m_s", "initial_theta_rad", "initial_q_rad_s", "initial_altitude_offset_m")


def request_from_msg(goal, current_state=None) -> PlanRequest:
    """The request of a goal (service or action); with ``from_current_state`` the initial
    fields come from ``current_state`` (an AircraftState), whose absence is a RequestError."""
    initial = {name: float(getattr(goal, name, 0.0)) for name in INITIAL_FIELDS}
    if getattr(goal, "from_current_state", False):
        if current_state is None:
            raise RequestError("from_current_state", True, "false until a sim/state has been received")
        s = current_state
        target = goal.altitude_m or None
        initial = {"initial_u_m_s": max(s.u_m_s, 1e-3), "initial_w_m_s": s.w_m_s, "initial_theta_rad": s.theta_rad,
                   "initial_q_rad_s": s.q_rad_s, "initial_altitude_offset_m": s.h_m - (target or s.h_m)}
    return PlanRequest(final_speed_m_s=goal.final_speed_m_s, altitude_m=goal.altitude_m,
                       num_control_points=goal.num_control_points, lift_rotor_diameter_m=goal.lift_rotor_diameter_m,
                       cruise_rotor_diameter_m=goal.cruise_rotor_diameter_m, mass_kg=goal.mass_kg,
                       transcription=goal.transcription, **initial)


def state_vector(msg):
    """[u, w, θ, q, x, h] of an AircraftState."""
    return [msg.u_m_s, msg.w_m_s, msg.theta_rad, msg.q_rad_s, msg.x_m, msg.h_m]


def plan_to_msg(plan: Plan, stamp=None) -> TransitionPlan:
    msg = TransitionPlan()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = names.ODOM_FRAME
    msg.status = plan.solver["status"]
    msg.success = bool(plan.success)
    msg.energy_j, msg.duration_s = float(plan.energy_j), float(plan.duration_s)
    msg.start_time_s = float(plan.start_time_s)
    msg.efficiency, msg.final_speed_m_s = float(plan.efficiency), float(plan.final_speed_m_s)
    msg.mass_kg = float(plan.config["mass_kg"])
    msg.iterations = int(plan.solver["iterations"])
    msg.wall_time_s = float(plan.solver["wall_time_s"])
    msg.transcription = plan.transcription
    msg.time_s = [float(v) for v in plan.time_s]
    for name in STATE_NAMES:
        setattr(msg, name, [float(v) for v in plan.states[name]])
    msg.alpha_rad = [float(v) for v in plan.alpha_rad]
    msg.lift_n = [float(v) for v in plan.lift_n]
    for g in ROTOR_GROUPS:
        setattr(msg, f"{g}_rad_s", [float(v) for v in plan.rotor_speed_rad_s[g]])
        setattr(msg, f"{g}_power_w", [float(v) for v in plan.power_w[g]])
        setattr(msg, f"{g}_control_points_rad_s", [float(v) for v in plan.control_points[g]])
    msg.elevator_rad = [float(v) for v in (plan.elevator_rad or [])]
    msg.elevator_control_points_rad = [float(v) for v in (plan.elevator_control_points_rad or [])]
    n = len(plan.control_points["cruise"])
    msg.control_time_s = [plan.duration_s * j / (n - 1) for j in range(n)]
    return msg


def plan_from_msg(msg: TransitionPlan) -> Plan:
    """The plan a TransitionPlan carries (what the message has of it: no solver details)."""
    tail = len(msg.elevator_control_points_rad) > 0
    return Plan(duration_s=msg.duration_s, energy_j=msg.energy_j, start_time_s=msg.start_time_s,
                final_speed_m_s=msg.final_speed_m_s, efficiency=msg.efficiency, success=msg.success,
                transcription=msg.transcription, solver={"status": msg.status, "iterations": msg.iterations,
                                                         "wall_time_s": msg.wall_time_s},
                control_points={g: list(getattr(msg, f"{g}_control_points_rad_s")) for g in ROTOR_GROUPS},
                time_s=list(msg.time_s), states={n: list(getattr(msg, n)) for n in STATE_NAMES},
                rotor_speed_rad_s={g: list(getattr(msg, f"{g}_rad_s")) for g in ROTOR_GROUPS},
                power_w={g: list(getattr(msg, f"{g}_power_w")) for g in ROTOR_GROUPS},
                alpha_rad=list(msg.alpha_rad), lift_n=list(msg.lift_n), config={"mass_kg": msg.mass_kg},
                elevator_rad=list(msg.elevator_rad) if tail else None,
                elevator_control_points_rad=list(msg.elevator_control_points_rad) if tail else None)
