"""Propeller coefficients (model/coefficients.py) by hand: a 10-inch rotor at 6000 rpm (n = 100
rev/s, D = 0.254 m) at sea level with T = 10 N, Q = 0.2 N·m, so P = QΩ = 125.66 W."""
import math

import pytest

from evtol_planner.model.coefficients import propeller_coefficients

OMEGA = 2 * math.pi * 100.0
ARGS = dict(thrust_n=10.0, torque_nm=0.2, power_w=0.2 * OMEGA, omega_rad_s=OMEGA, radius_m=0.127,
            density_kg_m3=1.225)


def test_coefficients_by_hand():
    c = propeller_coefficients(**ARGS, axial_speed_m_s=15.0, edgewise_speed_m_s=5.0)
    # C_T = 10 / (1.225 · 100² · 0.254⁴), C_Q = 0.2 / (1.225 · 100² · 0.254⁵)
    assert c.thrust == pytest.approx(0.196123233, rel=1e-8)
    assert c.torque == pytest.approx(0.0154427743, rel=1e-8)
    assert c.power == pytest.approx(2 * math.pi * c.torque, rel=1e-12)         # P = QΩ
    assert c.efficiency == pytest.approx(10 * 15 / (0.2 * OMEGA), rel=1e-12)    # TV/P
    assert c.advance_ratio == pytest.approx(5.0 / (OMEGA * 0.127), rel=1e-12)


def test_hover_and_rest_and_windmilling():
    assert propeller_coefficients(**ARGS).efficiency == 0.0                     # hover: no useful power
    rest = propeller_coefficients(**dict(ARGS, omega_rad_s=0.0))
    assert all(math.isnan(v) for v in (rest.thrust, rest.torque, rest.power, rest.advance_ratio))
    mill = propeller_coefficients(**dict(ARGS, power_w=-5.0), axial_speed_m_s=15.0)
    assert math.isnan(mill.efficiency)                                          # absorbs power from the flow
