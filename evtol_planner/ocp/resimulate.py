"""Independent check of a plan: integrate its controls through the numeric model with an
adaptive integrator (scipy solve_ivp, RK45/DOP853, rtol 1e-8) and compare with the plan."""
from __future__ import annotations

from dataclasses import asdict

import numpy as np
from scipy.integrate import solve_ivp

from ..model.aircraft import Aircraft, evaluate_model
from ..model.pitch import elevator_limit_rad
from ..model.pitch_hold import PitchHold
from ..model.dynamics import ROTOR_GROUPS, STATE_NAMES, electrical_fields, horizontal_speed_m_s, transition_efficiency
from .splines import ControlSchedule


def schedule_from_plan(plan, aircraft: Aircraft | None = None) -> ControlSchedule:
    """The plan's control splines; its elevator (a plan for an aircraft with a tail) within
    ``aircraft``'s elevator limit."""
    cp = np.array([plan.control_points[g] for g in ROTOR_GROUPS])
    limit = np.inf if aircraft is None else elevator_limit_rad(aircraft)
    return ControlSchedule(plan.duration_s, cp, plan.elevator_control_points_rad, limit)


def resimulate(aircraft: Aircraft, schedule, duration_s: float, initial_state, rtol=1e-8, atol=1e-8,
               output_times=None, pitch_hold: PitchHold | None = None, reference=None):
    """Integrates [state, energy] under ``schedule(t)`` (and ``schedule.elevator_rad(t)``)
    → dict in the plan's schema; in edgewise flow it counts the model evaluations whose annulus
    balances were not all met (``unconverged_evaluations``). With ``pitch_hold`` (an aircraft
    with a tail) the elevator adds its feedback on the pitch errors against ``reference`` =
    (time_s, states (K × 6)) of the plan, and the result reports the largest feedback
    (``pitch_hold``)."""
    last_phi = [None]
    if pitch_hold is not None:
        ref_t, ref_x = np.asarray(reference[0], dtype=float), np.asarray(reference[1], dtype=float)

    def elevator(t, y):
        planned = float(schedule.elevator_rad(t))
        if pitch_hold is None:
            return planned
        plan_state = [np.interp(t, ref_t, ref_x[:, i]) for i in range(6)]
        return pitch_hold.elevator_rad(aircraft, y, plan_state, planned)

    unsolved = []      # edgewise flow: times of evaluations with an annulus unsolved

    def rhs(t, y):
        # the previous evaluation's inflow angles start each bracketed search tight
        out = evaluate_model(aircraft, y[:6], schedule(t), phi_guess=last_phi[0], elevator_rad=elevator(t, y))
        last_phi[0] = out.phi_rad
        if out.converged is not None and not np.all(out.converged):
            unsolved.append(float(t))
        return np.concatenate([out.derivative, [out.power_w, out.electrical_power_w]])

    t_eval = np.linspace(0.0, duration_s, 301) if output_times is None else np.asarray(output_times)
    sol = solve_ivp(rhs, (0.0, duration_s), np.append(initial_state, [0.0, 0.0]), method="DOP853",
                    rtol=rtol, atol=atol, t_eval=t_eval, dense_output=False)
    if not sol.success:
        raise RuntimeError(f"re-simulation failed: {sol.message}")
    states = sol.y[:6].T
    speeds = schedule(sol.t)
    flown = np.array([elevator(t, y) for t, y in zip(sol.t, states)])
    outs = evaluate_model(aircraft, states, speeds, elevator_rad=flown)
    hold = {} if pitch_hold is None else {"pitch_hold": {
        **asdict(pitch_hold),
        "max_feedback_elevator_rad": float(np.abs(flown - schedule.elevator_rad(sol.t)).max())}}
    energy = float(sol.y[6, -1])
    final = states[-1]
    return {
        "schema": "evtol-transition/plan/1",
        "kind": "resimulation",
        "energy_j": energy,
        "duration_s": float(duration_s),
        "efficiency": float(transition_efficiency(aircraft.mass_kg, aircraft.gravity_m_s2, states[0], final, energy)),
        **electrical_fields(aircraft, aircraft.mass_kg, states, float(sol.y[7, -1])),
        "final_speed_m_s": float(horizontal_speed_m_s(final[0], final[1], final[2])),
        "solver": {"status": "solve_ivp " + ("success" if sol.success else "failed"), "iterations": int(sol.nfev),
                   "wall_time_s": None},
        # edgewise flow: the model evaluations with an annulus's balances unmet (their loads are
        # the Newton iterate's) and the span of their times; None in axial flow
        "unconverged_evaluations": len(unsolved) if aircraft.rotor_flow == "edgewise" else None,
        "unconverged_time_span_s": [min(unsolved), max(unsolved)] if unsolved else None,
        "time_s": sol.t.tolist(),
        "states": {n: states[:, i].tolist() for i, n in enumerate(STATE_NAMES)},
        "rotor_speed_rad_s": {g: speeds[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        "power_w": {g: outs.rotor_power_w[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
        "alpha_rad": outs.alpha_rad.tolist(),
        "lift_n": outs.lift_n.tolist(),
        **({"elevator_rad": flown.tolist()} if elevator_limit_rad(aircraft) else {}),
        **hold,
        "config": {"name": aircraft.name, "mass_kg": aircraft.mass_kg},
    }


def compare(plan, resim: dict, aircraft: Aircraft) -> dict:
    """Final-state differences and the worst violation of each constraint along the re-simulation."""
    lim = aircraft.limits
    p_final = {n: plan.states[n][-1] for n in STATE_NAMES}
    r_final = {n: resim["states"][n][-1] for n in STATE_NAMES}
    power = {g: np.array(resim["power_w"][g]) for g in ROTOR_GROUPS}
    theta = np.array(resim["states"]["theta_rad"])
    h = np.array(resim["states"]["h_m"])
    return {
        "energy_rel_diff": (resim["energy_j"] - plan.energy_j) / plan.energy_j,
        "electrical_energy_rel_diff": (resim["electrical_energy_j"] / plan.electrical_energy_j - 1
                                       if plan.electrical_energy_j and resim.get("electrical_energy_j") else None),
        "final_speed_rel_diff": (resim["final_speed_m_s"] - plan.final_speed_m_s) / plan.final_speed_m_s,
        "final_altitude_diff_m": r_final["h_m"] - p_final["h_m"],
        "final_state_diff": {n: r_final[n] - p_final[n] for n in STATE_NAMES},
        "violations": {
            "lift_power_w": float(max(0.0, max(power["lift_front"].max(), power["lift_rear"].max()) - lim.lift_power_max_w)),
            "cruise_power_w": float(max(0.0, power["cruise"].max() - lim.cruise_power_max_w)),
            "pitch_rad": float(max(0.0, np.abs(theta).max() - lim.pitch_max_rad)),
            "final_altitude_m": float(abs(h[-1] - h[0])),
            "final_speed_m_s": float(max(0.0, plan.request["final_speed_m_s"] - resim["final_speed_m_s"]))
            if plan.request else None,
        },
    }
