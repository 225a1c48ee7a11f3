"""International Standard Atmosphere, troposphere (0–11 km geopotential). Altitudes are
geometric (what the states and configs hold); the ISA laws are written in geopotential
altitude H = r₀ h / (r₀ + h), as in the tables of the U.S. Standard Atmosphere 1976."""
from __future__ import annotations

from .backend import NUMPY

SEA_LEVEL_TEMPERATURE_K = 288.15
SEA_LEVEL_PRESSURE_PA = 101_325.0
LAPSE_RATE_K_M = 0.0065
GAS_CONSTANT_J_KG_K = 287.052_87
STANDARD_GRAVITY_M_S2 = 9.806_65
EARTH_RADIUS_M = 6_356_766.0        # the effective radius of the 1976 standard
_EXPONENT = STANDARD_GRAVITY_M_S2 / (LAPSE_RATE_K_M * GAS_CONSTANT_J_KG_K)


def geopotential_altitude_m(altitude_m):
    """H = r₀ h / (r₀ + h) of the geometric altitude h."""
    return EARTH_RADIUS_M * altitude_m / (EARTH_RADIUS_M + altitude_m)


def temperature_k(altitude_m):
    """T = T0 − L·H (ISA troposphere, H geopotential)."""
    return SEA_LEVEL_TEMPERATURE_K - LAPSE_RATE_K_M * geopotential_altitude_m(altitude_m)


def pressure_pa(altitude_m, ops=NUMPY):
    """p(h) = p0 (T/T0)^(g0/(L R))."""
    return SEA_LEVEL_PRESSURE_PA * ops.power(temperature_k(altitude_m) / SEA_LEVEL_TEMPERATURE_K, _EXPONENT)


def density_kg_m3(altitude_m, ops=NUMPY):
    """ρ = p/(R T), the density used in eqs 8–9 and in the BEM loads (Table 2)."""
    return pressure_pa(altitude_m, ops) / (GAS_CONSTANT_J_KG_K * temperature_k(altitude_m))
