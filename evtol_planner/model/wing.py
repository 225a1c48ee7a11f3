"""Wing aerodynamics, paper eqs 8–13, with a wing incidence angle i_w in the lift law."""
from __future__ import annotations

from dataclasses import dataclass

from .backend import NUMPY


@dataclass(frozen=True)
class Wing:
    area_m2: float
    aspect_ratio: float
    oswald_efficiency: float
    zero_lift_drag_coefficient: float
    lift_slope_per_rad: float
    incidence_rad: float


def angle_of_attack_rad(u_m_s, w_m_s, ops=NUMPY):
    """Eq 11, α = atan(w/u), written as atan2 so that it stays defined for u ≤ 0."""
    return ops.arctan2(w_m_s, u_m_s)


def lift_coefficient(wing: Wing, alpha_rad):
    """C_L = C_Lα (α + i_w)."""
    return wing.lift_slope_per_rad * (alpha_rad + wing.incidence_rad)


def drag_coefficient(wing: Wing, lift_coefficient_value, ops=NUMPY):
    """Eq 10, C_D = C_D0 + C_L² / (π AR e0)."""
    return wing.zero_lift_drag_coefficient + lift_coefficient_value**2 / (
        ops.pi * wing.aspect_ratio * wing.oswald_efficiency)


def wing_forces_body_n(wing: Wing, u_m_s, w_m_s, density_kg_m3, ops=NUMPY):
    """Eqs 8, 9, 12, 13: returns (F_ax, F_az, L, D, α) in body axes (x forward, z down)."""
    alpha = angle_of_attack_rad(u_m_s, w_m_s, ops)
    dynamic_pressure = 0.5 * density_kg_m3 * (u_m_s**2 + w_m_s**2)
    cl = lift_coefficient(wing, alpha)
    cd = drag_coefficient(wing, cl, ops)
    lift = dynamic_pressure * wing.area_m2 * cl          # eq 8
    drag = dynamic_pressure * wing.area_m2 * cd          # eq 9
    force_x = -drag * ops.cos(alpha) + lift * ops.sin(alpha)   # eq 12
    force_z = -drag * ops.sin(alpha) - lift * ops.cos(alpha)   # eq 13
    return force_x, force_z, lift, drag, alpha
