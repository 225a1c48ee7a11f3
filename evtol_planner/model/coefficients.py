"""Propeller coefficients of a rotor's loads, in the propeller convention (rev/s and diameter)
that CCBlade, XROTOR and the APC data use:

    C_T = T / (ρ n² D⁴),   C_Q = Q / (ρ n² D⁵),   C_P = P / (ρ n³ D⁵) = 2π C_Q,
    η = T V / P,           μ = V_e / (Ω R)  (the edgewise advance ratio),

with n = Ω / 2π. Undefined (NaN) at rest; η is 0 in hover (V = 0) and NaN when the rotor
absorbs power from the flow or drives none."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PropellerCoefficients:
    thrust: float          # C_T
    torque: float          # C_Q
    power: float           # C_P
    efficiency: float      # η, propulsive
    advance_ratio: float   # μ, edgewise


def propeller_coefficients(thrust_n: float, torque_nm: float, power_w: float, omega_rad_s: float,
                           radius_m: float, density_kg_m3: float, axial_speed_m_s: float = 0.0,
                           edgewise_speed_m_s: float = 0.0) -> PropellerCoefficients:
    """The coefficients of loads (T, Q, P) at Ω, V and V_e (module docstring)."""
    n = omega_rad_s / (2 * math.pi)
    d = 2 * radius_m
    nan = float("nan")
    if n == 0:
        ct = cq = cp = mu = nan
    else:
        ct = thrust_n / (density_kg_m3 * n**2 * d**4)
        cq = torque_nm / (density_kg_m3 * n**2 * d**5)
        cp = power_w / (density_kg_m3 * n**3 * d**5)
        mu = edgewise_speed_m_s / (omega_rad_s * radius_m)
    if axial_speed_m_s == 0:
        eta = 0.0
    elif power_w > 0 and axial_speed_m_s > 0:
        eta = thrust_n * axial_speed_m_s / power_w
    else:
        eta = nan
    return PropellerCoefficients(ct, cq, cp, eta, mu)
