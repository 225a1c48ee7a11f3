"""Dynamics by hand, the numeric and CasADi back ends against each other, configuration errors."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from evtol_planner.config import ConfigError, aircraft_from_dict, CONFIG_DIR, PAPER_CODE_CONFIG
from evtol_planner.model.aircraft import evaluate_model
from evtol_planner.model.atmosphere import density_kg_m3


def test_isa_density_at_sea_level_and_1000m():
    assert float(density_kg_m3(0.0)) == pytest.approx(1.225, rel=1e-4)
    assert float(density_kg_m3(1000.0)) == pytest.approx(1.1117, rel=1e-3)


def test_gliding_derivative_by_hand(paper_aircraft):
    """Rotors stopped, u = 30 m/s, w = 0, θ = 0: only gravity and the wing (eqs 1–13)."""
    ac = paper_aircraft
    out = evaluate_model(ac, [30.0, 0.0, 0.0, 0.0, 0.0, 100.0], [0.0, 0.0, 0.0])
    rho = float(density_kg_m3(100.0))
    qbar = 0.5 * rho * 30.0**2
    cl = 2 * math.pi * 0.1                       # α = 0, i_w = 0.1
    cd = 0.0151 + cl**2 / (math.pi * 11.2 * 0.8)
    lift, drag = qbar * 39 * cl, qbar * 39 * cd
    t_front, t_rear, t_cruise = out.rotor_thrust_n
    du = (-drag + t_cruise) / 3724               # eq 1 with F_ax = −D (α = 0), eq 19
    dw = 9.81 - (lift + 4 * (t_front + t_rear)) / 3724   # eq 2 with F_az = −L, eq 20
    dq = 4 * (t_front - t_rear) * 1.0 / 1000.0   # eq 21, arms 1 m, Iyy 1000
    # a stopped rotor (speed floor) in 30 m/s flow windmills: some drag, no power
    assert t_cruise < 0 and abs(t_front) < 5.0
    assert out.derivative[0] == pytest.approx(du, rel=1e-9)
    assert out.derivative[1] == pytest.approx(dw, rel=1e-9)
    assert out.derivative[3] == pytest.approx(dq, abs=1e-12)
    assert out.derivative[4] == pytest.approx(30.0) and out.derivative[5] == pytest.approx(0.0, abs=1e-12)
    assert float(out.power_w) == pytest.approx(0.0, abs=1e-9)


_NODES = {}


def _numeric_vs_casadi(ac, state, speeds):
    from evtol_planner.model.symbolic import bem_node_function
    node = _NODES.setdefault(ac.name, bem_node_function(ac))
    out = evaluate_model(ac, state, speeds)
    phi = np.concatenate([out.phi_rad[0][0], out.phi_rad[0][1], out.phi_rad[1]])
    p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
    res = node(state=state, omega=speeds, phi=phi, p=p)
    return out, {k: np.asarray(v).ravel() for k, v in res.items()}


@settings(max_examples=30, deadline=None)
@example(u=0.1, w=5.0, theta=0.0, q=0.0, h=0.0, lift=0.0, cruise=0.0)     # stopped rotors in descent
@given(u=st.floats(0.1, 60), w=st.floats(-5, 5), theta=st.floats(-0.2, 0.2), q=st.floats(-0.5, 0.5),
       h=st.floats(0, 3000), lift=st.floats(0, 150), cruise=st.floats(0, 250))
def test_backends_agree(paper_aircraft, default_aircraft, u, w, theta, q, h, lift, cruise):
    """The numeric model and the CasADi node (at the numeric model's inflow angles) agree to
    1e-9. Except where a station has no momentum solution (a stopped rotor in descent, w > 0):
    the numeric model then uses blade-element loads without induction, which the CasADi form
    cannot represent (its BEM residual is not zero there, and the simulator's kernel hands such
    states to the numeric model)."""
    from evtol_planner.model.bem import momentum_solution_exists, station_geometry
    for ac in (paper_aircraft, default_aircraft):
        state = np.array([u, w, theta, q, 0.0, h])
        speeds = np.array([lift, 0.9 * lift, cruise])
        out, node = _numeric_vs_casadi(ac, state, speeds)
        xdot, power, residual = node["xdot"], node["power"], node["residual"]
        assert np.all(np.isfinite(out.derivative))
        exists = np.concatenate([momentum_solution_exists(speeds[0], -w, ac.lift_rotor, station_geometry(ac.lift_rotor)),
                                 momentum_solution_exists(speeds[1], -w, ac.lift_rotor, station_geometry(ac.lift_rotor)),
                                 momentum_solution_exists(speeds[2], u, ac.cruise_rotor, station_geometry(ac.cruise_rotor))])
        if not exists.all():
            assert w > 0 and np.all(np.abs(residual[~exists]) > 1e-6) and np.all(np.abs(residual[exists]) < 1e-8)
            continue
        scale = np.abs(out.derivative) + 1e-6
        assert np.all(np.abs(xdot - out.derivative) <= 1e-9 * scale + 1e-12)
        assert np.all(np.abs(power - out.rotor_power_w) <= 1e-9 * np.abs(out.rotor_power_w) + 1e-9)


def test_table_polar_backends_agree(default_aircraft):
    import casadi as ca
    from evtol_planner.model.backend import CASADI, NUMPY
    polar = default_aircraft.lift_rotor.airfoil
    alpha = np.linspace(-3.0, 3.0, 57)
    cl_n, cd_n = polar.coefficients(alpha, NUMPY)
    a = ca.MX.sym("a", len(alpha))
    f = ca.Function("f", [a], list(polar.coefficients(a, CASADI)))
    cl_c, cd_c = (np.asarray(v).ravel() for v in f(alpha))
    assert np.max(np.abs(cl_c - cl_n)) < 1e-12 and np.max(np.abs(cd_c - cd_n)) < 1e-12


def _config_dict():
    import yaml
    return yaml.safe_load(open(PAPER_CODE_CONFIG))


@pytest.mark.parametrize("path, value, words", [
    (("mass_kg",), -5, ["mass_kg", "allowed range"]),
    (("lift_rotor", "radius_m"), "big", ["radius_m", "number"]),
    (("wing", "area_m2"), float("nan"), ["area_m2"]),
    (("limits",), None, ["limits"]),
])
def test_config_errors_name_the_field(path, value, words):
    data = _config_dict()
    target = data
    for key in path[:-1]:
        target = target[key]
    if value is None:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    with pytest.raises(ConfigError) as exc:
        aircraft_from_dict(data, "test.yaml", CONFIG_DIR)
    for w in words:
        assert w in str(exc.value)


def test_broken_airfoil_table_is_rejected():
    data = _config_dict()
    data["lift_rotor"]["airfoil"] = {"type": "table", "alpha_deg": [0, 5, 3, 10], "cl": [0, 0.5, 0.3, 1], "cd": [0.01] * 4}
    with pytest.raises(ConfigError, match="strictly increasing"):
        aircraft_from_dict(data, "test.yaml", CONFIG_DIR)
    data["lift_rotor"]["airfoil"] = {"type": "table", "alpha_deg": [0, 3, 5, 10], "cl": [0, float("nan"), 0.3, 1], "cd": [0.01] * 4}
    with pytest.raises(ConfigError, match="cl"):
        aircraft_from_dict(data, "test.yaml", CONFIG_DIR)
