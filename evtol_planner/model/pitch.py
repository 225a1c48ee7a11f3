"""Longitudinal moments about the centre of gravity beyond the paper's eq 21: where the wing,
a horizontal tail with its elevator and the cruise rotor act, and what they add to eqs 1, 2
and 4. An aircraft without a ``Balance`` keeps the paper's model (M_a = 0, every force at the
CG but the lift rotors' eq 21).

Positions are body axes relative to the CG: x forward, z down (a surface above the CG has
z < 0). A force (F_x, F_z) at (x, z) has the pitching moment (nose up positive)

    M = z F_x − x F_z                                              (r × F, y component)

so lift ahead of the CG pitches up, drag above it pitches up, thrust above it pitches down.
Each surface sees the air at its own point, v + ω × r = (u + q z, w − q x): the pitch rate
changes the tail's angle of attack by ≈ q l_t / V, which is the tail's pitch damping
(C_mq,t = −2 a_t V_H l_t / c̄, Etkin & Reid, Dynamics of Flight, 3rd ed., eq 5.5,10).
"""
from __future__ import annotations

from dataclasses import dataclass

from .backend import NUMPY
from .wing import Wing, drag_coefficient, lift_coefficient


@dataclass(frozen=True)
class Tail:
    """A horizontal tail with a full-span elevator. Its surface is a ``Wing`` and its lift law
    the wing's (wing.py), on the local angle α_t = atan2(w_t, u_t) − ε + i_t + τ δ_e, with the
    downwash ε = k_ε C_L,w of the wing's lift coefficient (lifting-line far wake:
    k_ε = 2/(π AR_w), Etkin & Reid eq 3.4,10) and the tail's dynamic pressure that of its local
    flow (η_t = 1)."""

    surface: Wing                  # area, aspect ratio, e, C_D0, C_Lα, incidence i_t
    position_m: tuple              # (x, z) of its aerodynamic centre
    elevator_effectiveness: float  # τ = ∂α_t/∂δ_e
    elevator_limit_rad: float      # |δ_e| ≤ this
    downwash_per_lift_coefficient: float    # k_ε
    elevator_rate_limit_rad_s: float = 1.0  # |dδ_e/dt| ≤ this (the optimizer's bound)


@dataclass(frozen=True)
class Balance:
    """Where the forces act: the wing's aerodynamic centre (with its section moment
    coefficient about it, on the mean chord), the cruise rotor's thrust line, and a tail."""

    wing_position_m: tuple          # (x, z) of the wing's aerodynamic centre
    wing_mean_chord_m: float
    wing_pitching_moment_coefficient: float   # C_m,ac
    cruise_rotor_position_m: tuple  # (x, z) of its hub (thrust along body x)
    tail: Tail | None = None


def tail_of(aircraft) -> Tail | None:
    """The aircraft's horizontal tail, None without one."""
    return None if aircraft.balance is None else aircraft.balance.tail


def elevator_limit_rad(aircraft) -> float:
    """|δ_e| ≤ this: the tail's limit, 0 for an aircraft without a tail (no elevator)."""
    tail = tail_of(aircraft)
    return 0.0 if tail is None else tail.elevator_limit_rad


def pitching_moment_nm(position_m, force_x_n, force_z_n):
    """M = z F_x − x F_z of a force (F_x, F_z) applied at ``position_m`` = (x, z)."""
    x, z = position_m
    return z * force_x_n - x * force_z_n


def local_air_velocity_m_s(position_m, u_air_m_s, w_air_m_s, q_rad_s):
    """(u + q z, w − q x): the air-relative velocity at a point of the rotating body."""
    x, z = position_m
    return u_air_m_s + q_rad_s * z, w_air_m_s - q_rad_s * x


def surface_forces_body_n(area_m2, lift_coefficient, drag_coefficient, flow_angle_rad, speed_sq_m2_s2,
                          density_kg_m3, ops=NUMPY):
    """Eqs 8, 9, 12, 13 for a surface whose local flow comes at ``flow_angle_rad`` to body x:
    (F_x, F_z, L, D) in body axes."""
    dynamic_pressure = 0.5 * density_kg_m3 * speed_sq_m2_s2
    lift = dynamic_pressure * area_m2 * lift_coefficient
    drag = dynamic_pressure * area_m2 * drag_coefficient
    cos_a, sin_a = ops.cos(flow_angle_rad), ops.sin(flow_angle_rad)
    return -drag * cos_a + lift * sin_a, -drag * sin_a - lift * cos_a, lift, drag


def tail_forces_body_n(tail: Tail, u_air_m_s, w_air_m_s, q_rad_s, wing_lift_coefficient, elevator_rad,
                       density_kg_m3, ops=NUMPY):
    """(F_x, F_z, L_t, α_t) of the tail in body axes (class docstring)."""
    u_t, w_t = local_air_velocity_m_s(tail.position_m, u_air_m_s, w_air_m_s, q_rad_s)
    flow = ops.arctan2(w_t, u_t) - tail.downwash_per_lift_coefficient * wing_lift_coefficient
    deflected = flow + tail.elevator_effectiveness * elevator_rad
    cl = lift_coefficient(tail.surface, deflected)
    cd = drag_coefficient(tail.surface, cl, ops)
    fx, fz, lift, _ = surface_forces_body_n(tail.surface.area_m2, cl, cd, flow, u_t**2 + w_t**2, density_kg_m3, ops)
    return fx, fz, lift, deflected + tail.surface.incidence_rad


def wing_section_moment_nm(balance: Balance, wing_area_m2, u_air_m_s, w_air_m_s, density_kg_m3):
    """q̄ S c̄ C_m,ac: the wing's moment about its aerodynamic centre."""
    dynamic_pressure = 0.5 * density_kg_m3 * (u_air_m_s**2 + w_air_m_s**2)
    return dynamic_pressure * wing_area_m2 * balance.wing_mean_chord_m * balance.wing_pitching_moment_coefficient
