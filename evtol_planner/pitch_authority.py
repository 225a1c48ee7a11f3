"""Pitch control authority along a plan: at every plan point, how much nose-up and nose-down
moment the controls could still add to what the plan uses, without changing the vertical
force the lift rotors carry.

- **Lift-rotor differential thrust.** With the pair's total thrust S = T₁ + T₂ held, eq 21
  gives M = n(S L₁ − T₂(L₁ + L₂)), linear in T₂. Each rotor's thrust can range from its value
  at Ω = 0 to its value at the speed where its shaft power reaches P_lift,max (or Ω_max), at
  the point's inflow (the rotor maps: the optimizer's own rotor model), which bounds T₂.
- **Elevator** (a configuration with a tail, model/pitch.py): the tail's moment at δ_e = ±limit
  less its moment at the plan's δ_e, the state and rotor forces held.

``margin_nm`` is the smaller of the nose-up and nose-down reserves: how far the plan is from
running out of pitch control. ``rotor_share`` is the part of the control moment the plan takes
from differential thrust (against the elevator's deflection from 0).
"""
from __future__ import annotations

import numpy as np

from .model.atmosphere import density_kg_m3
from .model.dynamics import (ROTOR_GROUPS, STATE_NAMES, RotorForces, rotor_axial_speeds_m_s, rotor_edgewise_speeds_m_s,
                             state_derivative)
from .model.pitch import tail_of
from .model.rotor_map_2d import planner_rotor_loads

BISECTION_STEPS = 50


def _speed_at_power(power_of, power_w, shape, omega_max):
    """Ω ∈ [0, Ω_max] where the map's P(Ω) = ``power_of(Ω)`` reaches power_w at this inflow
    (vectorized bisection; Ω_max where the power stays below it)."""
    lo, hi = np.zeros(shape), np.full(shape, omega_max)
    below = power_of(hi) <= power_w
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        over = power_of(mid) > power_w
        hi, lo = np.where(over, mid, hi), np.where(over, lo, mid)
    return np.where(below, omega_max, lo)


def pitch_authority(aircraft, plan, elevator_rad=None) -> dict:
    """The authority along ``plan`` (a plan dict, docs/plan_schema.md) → arrays by name (N·m)
    and a summary; ``elevator_rad`` at the plan points (default: the plan's own, 0 without one)."""
    t = np.asarray(plan.time_s, dtype=float)
    x = np.stack([np.asarray(plan.states[n], dtype=float) for n in STATE_NAMES], -1)
    omega = np.stack([np.asarray(plan.rotor_speed_rad_s[g], dtype=float) for g in ROTOR_GROUPS], -1)
    if elevator_rad is None:
        elevator_rad = plan.elevator_rad
    delta = np.zeros_like(t) if elevator_rad is None else np.asarray(elevator_rad, dtype=float)
    n, l1, l2 = aircraft.lift_rotors_per_group, aircraft.front_arm_m, aircraft.rear_arm_m
    rho = density_kg_m3(x[:, 5])
    axial = rotor_axial_speeds_m_s(x[:, 0], x[:, 1])
    edgewise = rotor_edgewise_speeds_m_s(x[:, 0], x[:, 1])
    maps = planner_rotor_loads(aircraft)        # the optimizer's rotor model, axial or edgewise

    def loads(group, om):
        return maps(group, om, axial[group], edgewise[group], rho)
    t1, t2 = (loads(i, omega[:, i])[0] for i in (0, 1))
    tc = loads(2, omega[:, 2])[0]
    lim = aircraft.limits
    t_min = [loads(i, np.zeros_like(t))[0] for i in (0, 1)]
    t_max = [loads(i, _speed_at_power(lambda om, i=i: loads(i, om)[2], lim.lift_power_max_w, t.shape,
                                      lim.rotor_speed_max_rad_s))[0] for i in (0, 1)]
    total = t1 + t2
    used = n * (t1 * l1 - t2 * l2)
    t2_lo = np.maximum(t_min[1], total - t_max[0])
    t2_hi = np.minimum(t_max[1], total - t_min[0])
    rotor_max = n * (total * l1 - t2_lo * (l1 + l2))
    rotor_min = n * (total * l1 - t2_hi * (l1 + l2))
    elevator_up = elevator_down = elevator_used = np.zeros_like(t)
    tail = tail_of(aircraft)
    if tail is not None:
        forces = RotorForces(t1, t2, tc, 0.0, 0.0, 0.0)

        def moment(d):
            xdot, _ = state_derivative(aircraft, tuple(x[:, i] for i in range(6)), forces, elevator_rad=d)
            return xdot[3] * aircraft.pitch_inertia_kg_m2
        now = moment(delta)
        ends = (moment(np.full_like(t, tail.elevator_limit_rad)) - now,
                moment(np.full_like(t, -tail.elevator_limit_rad)) - now)
        elevator_up, elevator_down = np.maximum(*ends), -np.minimum(*ends)
        elevator_used = now - moment(np.zeros_like(t))
    up = np.maximum(rotor_max - used, 0.0) + elevator_up
    down = np.maximum(used - rotor_min, 0.0) + elevator_down
    margin = np.minimum(up, down)
    control = np.abs(used) + np.abs(elevator_used)
    share = np.where(control > 1e-9, np.abs(used) / np.where(control > 1e-9, control, 1.0), np.nan)
    k = int(np.argmin(margin))
    return {"time_s": t, "rotor_moment_nm": used, "rotor_min_nm": rotor_min, "rotor_max_nm": rotor_max,
            "elevator_moment_nm": elevator_used, "nose_up_reserve_nm": up, "nose_down_reserve_nm": down,
            "margin_nm": margin, "rotor_share": share,
            "summary": {"min_margin_nm": float(margin[k]), "min_margin_time_s": float(t[k]),
                        "min_margin_side": "nose up" if up[k] <= down[k] else "nose down",
                        "mean_rotor_share": float(np.nanmean(share)) if np.isfinite(share).any() else None,
                        "elevator": tail is not None}}
