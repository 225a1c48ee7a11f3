"""Dynamics by hand, the numeric and CasADi back ends against each other, configuration errors."""
import math

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from evtol_planner.config import ConfigError, aircraft_from_dict, CONFIG_DIR, PAPER_CODE_CONFIG
from evtol_planner.model.aircraft import evaluate_model
from evtol_planner.model.atmosphere import density_kg_m3


# U.S. Standard Atmosphere 1976, density at geometric altitude (NOAA/NASA/USAF 1976, Table I;
# 5 significant figures): the paper's 100 m and the range the requests allow
ISA_TABLE_KG_M3 = {0.0: 1.2250, 100.0: 1.2133, 500.0: 1.1673, 1000.0: 1.1117, 2000.0: 1.0066,
                   3000.0: 0.90925, 5000.0: 0.73643}


@pytest.mark.parametrize("altitude_m, density", sorted(ISA_TABLE_KG_M3.items()))
def test_isa_density_against_the_standard_table(altitude_m, density):
    assert float(density_kg_m3(altitude_m)) == pytest.approx(density, rel=6e-5)


def test_wing_lift_and_drag_by_hand(default_aircraft):
    """u = 40, w = 2 m/s at ρ = 1.225 (default wing: S 39 m², AR 11.2, e 0.8, C_D0 0.0151,
    i_w 0.1, and Helmbold's finite-wing slope C_Lα = 2πA/(2 + √(A² + 4)) = 70.372/13.3774 =
    5.26058 /rad): α = atan(0.05) = 0.049958, C_L = 5.26058·0.149958 = 0.788868,
    C_D = 0.0151 + 0.788868²/(π·11.2·0.8) = 0.037208, q = ½·1.225·1604 = 982.45 Pa,
    L = q S C_L = 30225.9 N, D = q S C_D = 1425.65 N; body forces (eqs 12–13)
    F_x = −D cos α + L sin α = 85.54 N, F_z = −D sin α − L cos α = −30259.4 N."""
    from evtol_planner.model.wing import wing_forces_body_n
    assert default_aircraft.wing.lift_slope_per_rad == pytest.approx(5.26058, rel=1e-6)
    fx, fz, lift, drag, alpha = (float(v) for v in wing_forces_body_n(default_aircraft.wing, 40.0, 2.0, 1.225))
    assert alpha == pytest.approx(0.049958, abs=1e-6)
    assert lift == pytest.approx(30225.9, rel=1e-5) and drag == pytest.approx(1425.65, rel=1e-5)
    assert fx == pytest.approx(85.54, abs=0.01) and fz == pytest.approx(-30259.4, rel=1e-5)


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


def _casadi_inflow_solver(ac):
    """An independent solve of eq 14 on the CasADi side: CasADi's own Newton rootfinder on the
    CasADi node's residual R(Φ) (normalized, station-wise), all other inputs fixed."""
    import casadi as ca
    from evtol_planner.model.symbolic import bem_node_function
    if ac.name not in _NODES:
        node = bem_node_function(ac)
        n_phi = node.size1_in("phi")
        phi, x, om, p = ca.SX.sym("phi", n_phi), ca.SX.sym("x", 6), ca.SX.sym("om", 3), ca.SX.sym("p", 3)
        residual = ca.Function("r", [phi, ca.vertcat(x, om, p)], [node(state=x, omega=om, phi=phi, p=p)["residual"]])
        solver = ca.rootfinder("inflow", "newton", residual, {"abstol": 1e-13, "max_iter": 50, "error_on_fail": False})
        _NODES[ac.name] = (node, solver)
    return _NODES[ac.name]


@settings(max_examples=30, deadline=None)
@example(u=0.1, w=5.0, theta=0.0, q=0.0, h=0.0, lift=0.0, cruise=0.0)     # stopped rotors in descent
@given(u=st.floats(0.1, 60), w=st.floats(-5, 5), theta=st.floats(-0.2, 0.2), q=st.floats(-0.5, 0.5),
       h=st.floats(0, 3000), lift=st.floats(0, 150), cruise=st.floats(0, 250))
def test_casadi_rootfinder_finds_the_numeric_inflow_angles_and_the_same_derivatives(
        paper_aircraft, default_aircraft, u, w, theta, q, h, lift, cruise):
    """CasADi's Newton rootfinder on the CasADi form of eq 14, started 0.005 rad below the numeric
    model's bracketed inflow angles, converges to roots of it, none below the numeric ones (the
    numeric root is the smallest: the canonical one); where the two solves agree (all but
    stalled stations with several roots) to 1e-8 rad, the CasADi node at its own angles gives
    the numeric ẋ and rotor powers to 1e-8. Except where a station has no momentum
    solution (a stopped rotor in descent, w > 0): the numeric model then uses blade-element loads
    without induction, which the CasADi form cannot represent (its residual is not zero at any
    angle there, and the simulator's kernel hands such states to the numeric model)."""
    from evtol_planner.model.bem import momentum_solution_exists, station_geometry
    for ac in (paper_aircraft, default_aircraft):
        node, solver = _casadi_inflow_solver(ac)
        state = np.array([u, w, theta, q, 0.0, h])
        speeds = np.array([lift, 0.9 * lift, cruise])
        p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
        out = evaluate_model(ac, state, speeds)
        assert np.all(np.isfinite(out.derivative))
        phi_numeric = np.concatenate([out.phi_rad[0][0], out.phi_rad[0][1], out.phi_rad[1]])
        exists = np.concatenate([momentum_solution_exists(speeds[0], -w, ac.lift_rotor, station_geometry(ac.lift_rotor)),
                                 momentum_solution_exists(speeds[1], -w, ac.lift_rotor, station_geometry(ac.lift_rotor)),
                                 momentum_solution_exists(speeds[2], u, ac.cruise_rotor, station_geometry(ac.cruise_rotor))])
        if not exists.all():
            residual = np.asarray(node(state=state, omega=speeds, phi=phi_numeric, p=p)["residual"]).ravel()
            assert w > 0 and np.all(np.abs(residual[~exists]) > 1e-6) and np.all(np.abs(residual[exists]) < 1e-8)
            continue
        phi = np.asarray(solver(phi_numeric - 0.005, np.concatenate([state, speeds, p]))).ravel()
        res = {k: np.asarray(v).ravel() for k, v in node(state=state, omega=speeds, phi=phi, p=p).items()}
        assert np.abs(res["residual"]).max() < 1e-9                 # Newton found roots
        assert np.all(phi > phi_numeric - 1e-8)                       # none below the canonical one
        if np.abs(phi - phi_numeric).max() > 1e-8:
            assert (np.abs(phi - phi_numeric) > 1e-8).sum() <= 3       # a few stalled stations
            continue
        scale = np.abs(out.derivative) + 1e-6
        assert np.all(np.abs(res["xdot"] - out.derivative) <= 1e-8 * scale + 1e-10)
        assert np.all(np.abs(res["power"] - out.rotor_power_w) <= 1e-8 * np.abs(out.rotor_power_w) + 1e-8)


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


def test_a_config_with_a_base_is_that_config_with_its_own_top_level_fields(tmp_path):
    """The shipped lift_plus_cruise_edgewise.yaml is the default aircraft with rotor_flow:
    edgewise and its own name, its airfoil files found beside the base; a chain of bases
    resolves from anywhere, and a missing base, a base that is not a file name, or a cycle is
    refused naming the field."""
    from evtol_planner.config import DEFAULT_CONFIG, load_aircraft

    default = load_aircraft()
    edge = load_aircraft(CONFIG_DIR / "lift_plus_cruise_edgewise.yaml")
    assert (edge.name, edge.rotor_flow, default.rotor_flow) == ("lift_plus_cruise_edgewise", "edgewise", "axial")
    assert edge.wing == default.wing and edge.limits == default.limits
    assert edge.mass_kg == default.mass_kg and np.array_equal(edge.lift_rotor.r_m, default.lift_rotor.r_m)
    from evtol_planner.model.backend import NUMPY
    alpha = np.linspace(-0.5, 0.5, 11)
    assert np.array_equal(edge.cruise_rotor.airfoil.coefficients(alpha, NUMPY)[0],
                          default.cruise_rotor.airfoil.coefficients(alpha, NUMPY)[0])
    # a chain from another folder: this file's fields win, the base's relative airfoil paths hold
    (tmp_path / "heavier.yaml").write_text(f"base: {CONFIG_DIR / 'lift_plus_cruise_edgewise.yaml'}\nmass_kg: 2000\n")
    heavier = load_aircraft(tmp_path / "heavier.yaml")
    assert (heavier.mass_kg, heavier.rotor_flow, heavier.name) == (2000, "edgewise", "lift_plus_cruise_edgewise")
    for text, words in (("base: missing.yaml\n", "file not found"), ("base: 3\n", "field 'base'"),
                        ("base: loop.yaml\n", "field 'base' chains more than")):
        (tmp_path / "loop.yaml").write_text(text)
        with pytest.raises(ConfigError, match=words):
            load_aircraft(tmp_path / "loop.yaml")
    assert DEFAULT_CONFIG.exists()
