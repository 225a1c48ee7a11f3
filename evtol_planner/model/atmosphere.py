"""International Standard Atmosphere, troposphere (0–11 km)."""
from __future__ import annotations

from .backend import NUMPY

SEA_LEVEL_TEMPERATURE_K = 288.15
SEA_LEVEL_PRESSURE_PA = 101_325.0
LAPSE_RATE_K_M = 0.0065
GAS_CONSTANT_J_KG_K = 287.052_87
STANDARD_GRAVITY_M_S2 = 9.806_65
_EXPONENT = STANDARD_GRAVITY_M_S2 / (LAPSE_RATE_K_M * GAS_CONSTANT_J_KG_K)


def temperature_k(altitude_m):
    """T(h) = T0 − L·h (ISA troposphere)."""
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_M * altitude_m


def pressure_pa(altitude_m, ops=NUMPY):
    """p(h) = p0 (T/T0)^(g0/(L R))."""
    return SEA_LEVEL_PRESSURE_PA * ops.power(temperature_k(altitude_m) / SEA_LEVEL_TEMPERATURE_K, _EXPONENT)


def density_kg_m3(altitude_m, ops=NUMPY):
    """ρ = p/(R T), the density used in eqs 8–9 and in the BEM loads (Table 2)."""
    return pressure_pa(altitude_m, ops) / (GAS_CONSTANT_J_KG_K * temperature_k(altitude_m))
