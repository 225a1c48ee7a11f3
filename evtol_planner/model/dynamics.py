"""3-DOF longitudinal flight dynamics, paper eqs 1–6, with rotor forces eqs 19–21 and the
energy state of eq 24. State x = [u, w, θ, q, x, h] (h altitude, up positive: ḣ = −ż)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .atmosphere import density_kg_m3
from .backend import NUMPY
from .powertrain import battery_power_w
from .pitch import local_air_velocity_m_s, pitching_moment_nm, tail_forces_body_n, wing_section_moment_nm
from .wing import lift_coefficient, wing_forces_body_n

STATE_NAMES = ("u_m_s", "w_m_s", "theta_rad", "q_rad_s", "x_m", "h_m")
ROTOR_GROUPS = ("lift_front", "lift_rear", "cruise")


@dataclass(frozen=True)
class RotorForces:
    """Thrust (N), shaft power (W) and in-plane H-force (N, along the rotor's edgewise stream;
    0 for rotors in axial flow, edgewise.py) of ONE rotor of each group."""

    thrust_front_n: object
    thrust_rear_n: object
    thrust_cruise_n: object
    power_front_w: object
    power_rear_w: object
    power_cruise_w: object
    h_force_front_n: object = 0.0
    h_force_rear_n: object = 0.0
    h_force_cruise_n: object = 0.0


def rotor_axial_speeds_m_s(u_m_s, w_m_s):
    """Axial inflow seen by the rotors from the (air-relative) body velocity: the cruise rotor
    sees u, the lift rotors (thrust along −z body) see −w (climb, w < 0, is inflow into the
    lift rotor disks)."""
    return -w_m_s, -w_m_s, u_m_s


def rotor_edgewise_speeds_m_s(u_m_s, w_m_s):
    """In-plane (edgewise) air speed seen by the rotors, signed along body x for the lift
    rotors (u: forward flight) and along body z for the cruise rotor (w: incidence); the
    stream relative to a rotor runs the other way, and its H-force with it (edgewise.py)."""
    return u_m_s, u_m_s, w_m_s


def propulsive_forces(aircraft, rotors: RotorForces):
    """Eqs 19–21 with the H-forces: F_px = T_cruise − n(H_1 + H_2); F_pz = −n(T_1 + T_2) − H_c
    (thrust up, along −z body: the paper's eq 20 sign is a typo, its code has the minus);
    M_p = n(T_1 L_1 − T_2 L_2) (the lift rotors' hubs at the CG's height: their H-forces have
    no arm). Each H acts along its rotor's stream, against the edgewise speed of
    ``rotor_edgewise_speeds_m_s``."""
    n = aircraft.lift_rotors_per_group
    force_x = rotors.thrust_cruise_n - n * (rotors.h_force_front_n + rotors.h_force_rear_n)
    force_z = -n * (rotors.thrust_front_n + rotors.thrust_rear_n) - rotors.h_force_cruise_n
    moment = n * (rotors.thrust_front_n * aircraft.front_arm_m - rotors.thrust_rear_n * aircraft.rear_arm_m)
    return force_x, force_z, moment


def total_power_w(aircraft, rotors: RotorForces):
    """Eq 24 right-hand side: Ė = P_lift + P_cruise over all rotors."""
    n = aircraft.lift_rotors_per_group
    return n * (rotors.power_front_w + rotors.power_rear_w) + rotors.power_cruise_w


def electrical_power_w(aircraft, shaft_power_w, ops=NUMPY):
    """The power taken from the battery for a total shaft power (powertrain.py); without a
    powertrain the shaft power itself (the paper's energy, eq 24)."""
    if aircraft.powertrain is None:
        return shaft_power_w
    return battery_power_w(aircraft.powertrain, shaft_power_w, ops)


def state_derivative(aircraft, state, rotors: RotorForces, mass_kg=None, ops=NUMPY, air_velocity_m_s=None,
                     elevator_rad=0.0):
    """Eqs 1–6. ``state`` is a sequence (u, w, θ, q, x, h); returns (ẋ tuple, extras dict).
    ``air_velocity_m_s`` (u_a, w_a): the air-relative body velocity in wind (wind.py), which
    the wing sees; the kinematic terms keep the inertial u, w. None: still air. An aircraft
    with a ``balance`` (pitch.py) adds the moments of its wing, tail (deflected by
    ``elevator_rad``) and cruise rotor, and the tail's force; without one, eq 4 has no
    aerodynamic moment (the paper's model)."""
    u, w, theta, q, _x, h = state
    u_air, w_air = (u, w) if air_velocity_m_s is None else air_velocity_m_s
    m = aircraft.mass_kg if mass_kg is None else mass_kg
    g = aircraft.gravity_m_s2
    rho = density_kg_m3(h, ops)
    fpx, fpz, moment = propulsive_forces(aircraft, rotors)
    balance = aircraft.balance
    extras = {}
    if balance is None:
        fax, faz, lift, drag, alpha = wing_forces_body_n(aircraft.wing, u_air, w_air, rho, ops)
    else:
        fax, faz, lift, drag, alpha, moment = _balanced(aircraft, balance, u_air, w_air, q, rho, rotors, moment,
                                                        elevator_rad, extras, ops)
    sin_t, cos_t = ops.sin(theta), ops.cos(theta)
    du = -q * w - g * sin_t + (fax + fpx) / m            # eq 1
    dw = q * u + g * cos_t + (faz + fpz) / m             # eq 2
    dtheta = q                                           # eq 3
    dq = moment / aircraft.pitch_inertia_kg_m2           # eq 4
    dx = u * cos_t + w * sin_t                           # eq 5
    dh = u * sin_t - w * cos_t                           # eq 6 (ż there is climb, h up here)
    shaft = total_power_w(aircraft, rotors)
    extras.update({"alpha_rad": alpha, "lift_n": lift, "drag_n": drag, "density_kg_m3": rho,
                   "power_w": shaft, "electrical_power_w": electrical_power_w(aircraft, shaft, ops)})
    return (du, dw, dtheta, dq, dx, dh), extras


def _balanced(aircraft, balance, u_air, w_air, q, rho, rotors, rotor_moment, elevator_rad, extras, ops):
    """The wing at its aerodynamic centre, the tail and the cruise rotor's thrust line
    (pitch.py): (F_ax, F_az of wing and tail, wing L, D, α, the total moment about the CG)."""
    u_w, w_w = local_air_velocity_m_s(balance.wing_position_m, u_air, w_air, q)
    fax, faz, lift, drag, alpha = wing_forces_body_n(aircraft.wing, u_w, w_w, rho, ops)
    moment = (rotor_moment + pitching_moment_nm(balance.wing_position_m, fax, faz)
              + wing_section_moment_nm(balance, aircraft.wing.area_m2, u_w, w_w, rho)
              + pitching_moment_nm(balance.cruise_rotor_position_m, rotors.thrust_cruise_n, -rotors.h_force_cruise_n))
    extras["tail_lift_n"] = 0.0
    if balance.tail is not None:
        ftx, ftz, tail_lift, tail_alpha = tail_forces_body_n(balance.tail, u_air, w_air, q,
                                                             lift_coefficient(aircraft.wing, alpha), elevator_rad,
                                                             rho, ops)
        moment = moment + pitching_moment_nm(balance.tail.position_m, ftx, ftz)
        fax, faz = fax + ftx, faz + ftz
        extras.update(tail_lift_n=tail_lift, tail_alpha_rad=tail_alpha)
    extras["aerodynamic_moment_nm"] = moment - rotor_moment
    return fax, faz, lift, drag, alpha, moment


def horizontal_speed_m_s(u, w, theta, ops=NUMPY):
    """Earth-frame horizontal speed ẋ (eq 5)."""
    return u * ops.cos(theta) + w * ops.sin(theta)


def transition_efficiency(mass_kg, gravity_m_s2, initial_state, final_state, energy_j):
    """Eq 25: η = (½ m ΔV² + m g Δh) / E, with V the earth-frame speed."""
    def speed_sq(s):
        u, w, theta = s[0], s[1], s[2]
        vx = u * np.cos(theta) + w * np.sin(theta)
        vh = u * np.sin(theta) - w * np.cos(theta)
        return vx**2 + vh**2

    delta_ke = 0.5 * mass_kg * (speed_sq(final_state) - speed_sq(initial_state))
    delta_pe = mass_kg * gravity_m_s2 * (final_state[5] - initial_state[5])
    return (delta_ke + delta_pe) / energy_j


def electrical_fields(aircraft, mass_kg, states, electrical_energy_j) -> dict:
    """``objective`` (the energy the plan minimizes), and with a powertrain
    ``electrical_energy_j`` (taken from the battery) and ``electrical_efficiency`` (eq 25 on
    it); ``energy_j`` and ``efficiency`` are always the shaft's (eqs 24–25)."""
    if aircraft.powertrain is None:
        return {"objective": "energy_j", "electrical_energy_j": None, "electrical_efficiency": None}
    eff = transition_efficiency(mass_kg, aircraft.gravity_m_s2, states[0], states[-1], electrical_energy_j)
    return {"objective": "electrical_energy_j", "electrical_energy_j": float(electrical_energy_j),
            "electrical_efficiency": float(eff)}
