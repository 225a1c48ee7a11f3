"""Edgewise rotor maps (model/rotor_map_2d.py): the scaling premise in two angles, the axial
limit, the parities in χ, and the point data the optimizer differentiates. A coarse table
(ψ every 0.025 rad, χ every 0.15 rad to 1.5 and the shipped table's top row, knots every
0.075 rad) keeps the tabulation to a minute;
every property here but the plan's holds for any table."""
import dataclasses

import casadi as ca
import numpy as np
import pytest

from evtol_planner.model.edgewise import edgewise_rotor_loads
from evtol_planner.model.rotor_map import rotor_map
from evtol_planner.model.rotor_map_2d import (CHI_LIMIT_RAD, EdgewiseRotorMap, edgewise_angle_rad,
                                              edgewise_reference_speed_squared_m2_s2, tabulate_edgewise_coefficients)
from evtol_planner.model.rotor_map import advance_angle_rad

PSI = np.linspace(-1.55, 1.55, 125)
CHI = np.append(np.linspace(0.0, 1.5, 11), CHI_LIMIT_RAD)    # the shipped table's top row too


@pytest.fixture(scope="module")
def coarse_maps(request):
    from evtol_planner.config import load_aircraft
    ac = load_aircraft()
    maps = {}
    for rotor in (ac.lift_rotor, ac.cruise_rotor):
        table = tabulate_edgewise_coefficients(rotor, rotor.radius_m, PSI, CHI)
        maps[rotor.radius_m] = EdgewiseRotorMap(rotor_map(rotor), PSI, CHI, *table, psi_knot_step_rad=0.075)
    return ac, maps


@pytest.mark.parametrize("omega, axial, edgewise", [(110.0, 0.5, 12.0), (30.0, -1.0, 25.0), (160.0, 30.0, 2.0),
                                                    (4.0, 2.0, 40.0)])
def test_the_loads_scale_with_the_square_of_the_speed_at_fixed_angles(default_aircraft, omega, axial, edgewise):
    """T = ρs_e²πR² c_T(ψ, χ), Q = ρs_e²πR³ c_Q, H = ρs_e²πR² c_H: the edgewise BEM at a flight
    point equals the tabulation at that point's (ψ, χ) and another reference speed, to 1e-8."""
    rotor = default_aircraft.lift_rotor if omega < 150 else default_aircraft.cruise_rotor
    r, rho = rotor.radius_m, 1.1
    psi = float(advance_angle_rad(omega, axial, r))
    chi = float(edgewise_angle_rad(omega, axial, edgewise, r))
    c_t, c_q, c_h, converged = tabulate_edgewise_coefficients(rotor, r, np.array([psi]), np.array([0.0, chi / 2, chi]))
    loads = edgewise_rotor_loads(rotor, omega, axial, edgewise, rho)
    assert converged[-1, 0] and loads.converged
    s2 = edgewise_reference_speed_squared_m2_s2(omega, axial, edgewise, r)
    for value, coefficient, length in ((loads.thrust_n, c_t, r**2), (loads.torque_nm, c_q, r**3),
                                       (loads.h_force_n, c_h, r**2)):
        assert float(value) == pytest.approx(rho * s2 * np.pi * length * coefficient[-1, 0], rel=1e-8, abs=1e-8)


def test_at_zero_edgewise_angle_it_is_the_axial_map(coarse_maps):
    """Δ(ψ, 0) = 0: c_T, c_Q of the axial map to 1e-12 over ψ, and no H-force."""
    ac, maps = coarse_maps
    psi = np.linspace(-1.5, 1.5, 301)
    for m in maps.values():
        c_t, c_q, c_h = m.coefficients(psi, 0.0)
        a_t, a_q = m.axial.coefficients(psi)
        assert np.abs(c_t - a_t).max() <= 1e-12 and np.abs(c_q - a_q).max() <= 1e-12
        assert np.abs(c_h).max() <= 1e-14


def test_thrust_and_torque_are_even_and_the_h_force_odd_in_the_edgewise_angle(coarse_maps):
    _, maps = coarse_maps
    psi, chi = np.meshgrid(np.linspace(-1.0, 1.0, 21), np.linspace(0.02, 1.4, 15))
    for m in maps.values():
        plus, minus = m.coefficients(psi, chi), m.coefficients(psi, -chi)
        for a, b, sign in zip(plus, minus, (1, 1, -1)):
            assert np.abs(a - sign * b).max() <= 1e-12 * np.abs(a).max()
        # the lift rotor's H-force is the rotor's drag: along the stream, growing with χ at hover ψ
    lift = maps[min(maps)]
    h = lift.coefficients(np.zeros(5), np.array([0.05, 0.1, 0.2, 0.3, 0.45]))[2]
    assert np.all(h > 0) and np.all(np.diff(h) > 0)


def test_the_edgewise_point_data_node_has_the_spline_nodes_values_and_derivatives(coarse_maps, monkeypatch):
    """As for the axial maps (test_rotor_map.py): the node on point data (ψ0, χ0 and each
    coefficient's value and first and second derivatives, compiled, held when differentiated)
    and the node that calls the 2-D splines in its graph agree in values, Jacobian and
    Hessian to 1e-9, in hover, in the lift rotors' edgewise flight and at incidence; and at zero
    edgewise speed (hover: u = w = 0) the edgewise node is the axial node to 1e-9."""
    from evtol_planner.ocp import rotor_models
    ac, maps = coarse_maps
    monkeypatch.setattr(rotor_models, "edgewise_rotor_map", lambda rotor: maps[rotor.radius_m])
    edge_ac = dataclasses.replace(ac, rotor_flow="edgewise")
    model, axial_model = rotor_models.RotorMapModel(edge_ac), rotor_models.RotorMapModel(ac)
    p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
    x, om, q = ca.SX.sym("x", 6), ca.SX.sym("om", 3), ca.SX.sym("q", model.data_rows)
    v = ca.vertcat(x, om)

    def derivatives(out):
        y = ca.vertcat(out["xdot"], out["power"], out["upper_power"], out["thrust"])
        return [y, ca.jacobian(y, v), ca.hessian(ca.sum1(y), v)[0]]
    taylor = ca.Function("t", [x, om, q], derivatives(model.node(state=x, omega=om, p=p, q=q, elevator=0)))
    spline = ca.Function("s", [x, om], derivatives(model.spline_node(state=x, omega=om, p=p, elevator=0)))
    for state, omega in (([20.0, -1.5, 0.05, 0.01, 80.0, 300.0], [60.0, 45.0, 110.0]),
                         ([8.0, 0.6, 0.02, 0.0, 10.0, 300.0], [100.0, 98.0, 40.0]),
                         ([40.0, 3.0, 0.1, 0.0, 400.0, 300.0], [3.0, 2.0, 150.0])):
        for a, b in zip(taylor(state, omega, model.data(state, omega, p)), spline(state, omega)):
            a, b = np.array(a), np.array(b)
            assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())
        jac = ca.Function("j", [x, om], [ca.jacobian(model.data(x, om, p), v)])
        assert np.abs(np.array(jac(state, omega))).max() == 0.0
    hover, omega = [0.0, 0.0, 0.0, 0.0, 0.0, 300.0], [100.0, 102.0, 20.0]
    edge = model.node(state=hover, omega=omega, p=p, q=model.data(hover, omega, p), elevator=0)
    axial = axial_model.node(state=hover, omega=omega, p=p, q=axial_model.data(hover, omega, p), elevator=0)
    for name in ("xdot", "power", "thrust", "torque", "upper_power"):
        a, b = np.array(edge[name]), np.array(axial[name])
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())


def test_the_casadi_splines_are_the_fit(coarse_maps):
    """The optimizer's 2-D splines (casadi.bspline of the increment and its derivative
    splines) equal the numeric fit, and their first derivatives its central differences."""
    _, maps = coarse_maps
    points = [(-0.4, 0.1), (0.0, 0.3), (0.05, -0.7), (0.3, 1.2), (1.0, 0.02)]
    for m in maps.values():
        taylor = m.taylor_function()
        for psi, chi in points:
            out = [float(v) for v in taylor(psi, chi)]
            values = m.coefficients(psi, chi)
            for k, value in zip((0, 6, 18), values):       # c_T, c_Q, c_H (each 6 Taylor terms)
                assert out[k] == pytest.approx(float(value), rel=1e-12, abs=1e-15)
            h = 1e-6
            for k, value in zip((0, 6, 18), range(3)):
                d_psi = (m.coefficients(psi + h, chi)[value] - m.coefficients(psi - h, chi)[value]) / (2 * h)
                d_chi = (m.coefficients(psi, chi + h)[value] - m.coefficients(psi, chi - h)[value]) / (2 * h)
                assert out[k + 1] == pytest.approx(float(d_psi), rel=1e-5, abs=1e-9)
                assert out[k + 2] == pytest.approx(float(d_chi), rel=1e-5, abs=1e-9)


def test_a_plan_on_edgewise_maps_gains_from_translational_lift(coarse_maps, monkeypatch):
    """The nominal request planned with the edgewise maps (−3.35 %
    with the shipped one, benchmarks/edgewise_plan.py) solves and costs over 2 % less shaft
    energy than on the axial maps, and its lift rotors turn slower at the same forward speed
    (15 m/s): translational lift."""
    from evtol_planner.ocp import rotor_models
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest
    ac, maps = coarse_maps
    monkeypatch.setattr(rotor_models, "edgewise_rotor_map", lambda rotor: maps[rotor.radius_m])
    axial = ProblemCache(ac).solve(PlanRequest())
    edge = ProblemCache(dataclasses.replace(ac, rotor_flow="edgewise")).solve(PlanRequest())
    assert axial.success and edge.success
    assert edge.energy_j < 0.98 * axial.energy_j
    lift_at_15 = [sol.rotor_speed_rad_s[np.argmax(sol.states[:, 0] >= 15.0), 0] for sol in (axial, edge)]
    assert lift_at_15[1] < lift_at_15[0]


def test_each_edgewise_row_is_the_least_squares_fit_of_that_row_on_the_axial_knots(default_aircraft):
    """Δ is taken over the axial *fit*, on the axial map's knots: at every χ > 0 row the map
    is the least-squares cubic of that row's own samples (to 1e-12), so a step of the axial
    table (here at ψ = 0.2, as the axial BEM has near its folds) that the edgewise rows do not
    have stays out of them. A synthetic table: the construction, not the BEM, is under test."""
    from scipy.interpolate import make_lsq_spline

    from evtol_planner.model.rotor_map import KNOT_STEP_RAD
    axial = rotor_map(default_aircraft.lift_rotor)
    psi = np.linspace(-1.55, 1.55, 621)
    chi = np.array([0.0, 0.1, 0.2, 0.3])
    a_t, a_q = axial.coefficients(psi)
    step = np.where(psi > 0.2, 1e-3, 0.0)
    rows_t = np.stack([a_t + step] + [a_t + 0.01 * c * np.cos(psi) for c in chi[1:]])
    rows_q = np.stack([a_q + step] + [a_q + 0.002 * c * np.sin(psi) for c in chi[1:]])
    rows_h = np.stack([0.0 * psi] + [0.003 * c * np.cos(2 * psi) for c in chi[1:]])
    m = EdgewiseRotorMap(axial, psi, chi, rows_t, rows_q, rows_h, np.ones(rows_t.shape, bool))
    inner = np.arange(psi[0] + KNOT_STEP_RAD, psi[-1] - 0.5 * KNOT_STEP_RAD, KNOT_STEP_RAD)
    knots = np.concatenate([[psi[0]] * 4, inner, [psi[-1]] * 4])
    for j in range(1, len(chi)):
        fitted = m.coefficients(psi, np.full_like(psi, chi[j]))
        for got, rows in zip(fitted, (rows_t, rows_q, rows_h)):
            own = make_lsq_spline(psi, rows[j], knots, k=3)(psi)
            assert np.abs(got - own).max() <= 1e-12


def test_a_lift_rotor_stopped_in_the_cruise_stream_lies_inside_the_table(coarse_maps):
    """At the nominal plan's end the lift rotors are stopped in the 45 m/s stream with a little
    axial flow (χ ≈ 1.53: Ω_a R ≈ V_e/25). The table reaches π/2 − 1e-3, so the point lies
    inside it: the map has its χ-slope there (the Taylor data's ∂/∂χ is not the hold's 0), and
    its thrust and H-force are the azimuthal BEM's within 2 % on this coarse table."""
    ac, maps = coarse_maps
    rotor = ac.lift_rotor
    m = maps[rotor.radius_m]
    omega, axial, edgewise, rho = 0.0, 1.3, 45.0, 1.2
    psi = float(advance_angle_rad(omega, axial, rotor.radius_m))
    chi = float(edgewise_angle_rad(omega, axial, edgewise, rotor.radius_m))
    assert 1.5 < chi < m.chi_rad[-1] == CHI_LIMIT_RAD
    c_t_slope = float(m.taylor_function()(psi, chi)[2])          # ∂c_T/∂χ
    assert abs(c_t_slope) > 1e-4
    loads = edgewise_rotor_loads(rotor, omega, axial, edgewise, rho)
    assert loads.converged
    s2 = edgewise_reference_speed_squared_m2_s2(omega, axial, edgewise, rotor.radius_m)
    c_t, _, c_h = m.coefficients(psi, chi)
    area = np.pi * rotor.radius_m**2
    assert float(rho * s2 * area * c_t) == pytest.approx(float(loads.thrust_n), rel=0.02)
    assert float(rho * s2 * area * c_h) == pytest.approx(float(loads.h_force_n), rel=0.02)


def test_the_maps_loads_and_the_tracking_law_inverting_them(coarse_maps, monkeypatch):
    """``EdgewiseRotorMap.loads`` is the axial map's at V_e = 0 and ρ s_e² πR² (c_T, R c_Q,
    R c_Q Ω, c_H) in the stream (to 1e-12), and so is its compiled form at one point; the
    tracking law of an edgewise
    aircraft (guidance.Tracker) finds the Ω whose edgewise-map thrust is the one asked for,
    which in a 20 m/s stream is a slower lift rotor than the axial map's (translational lift);
    the pitch authority bounds the lift rotors on the same maps."""
    from evtol_planner.closed_loop import guidance

    ac, maps = coarse_maps
    lift = maps[ac.lift_rotor.radius_m]
    t_e, q_e, p_e, h_e = lift.loads(np.array([90.0]), np.array([1.0]), np.array([0.0]), 1.1)
    t_a, q_a, p_a = lift.axial.loads(np.array([90.0]), np.array([1.0]), 1.1)
    assert np.allclose([t_e, q_e, p_e], [t_a, q_a, p_a], rtol=1e-12) and abs(float(h_e[0])) < 1e-9
    t, q, p, h = lift.loads(90.0, 1.0, 20.0, 1.1)
    r = lift.radius_m
    force = 1.1 * np.pi * r**2 * edgewise_reference_speed_squared_m2_s2(90.0, 1.0, 20.0, r)
    c_t, c_q, c_h = lift.coefficients(advance_angle_rad(90.0, 1.0, r), edgewise_angle_rad(90.0, 1.0, 20.0, r))
    assert np.allclose([t, q, p, h], [force * c_t, force * r * c_q, force * r * c_q * 90.0, force * c_h], rtol=1e-12)
    # one point through the compiled form (the tracking law's path) is the numpy one
    rng = np.random.default_rng(3)
    for om, vx, ve, rho in zip(rng.uniform(0, 150, 20), rng.uniform(-5, 40, 20), rng.uniform(-50, 50, 20),
                               rng.uniform(0.9, 1.3, 20)):
        compiled = [float(v) for v in lift.loads_function()(om, vx, ve, rho)]
        assert np.allclose(compiled, [float(v) for v in lift.loads(om, vx, ve, rho)], rtol=1e-12, atol=1e-9)
    from evtol_planner.model import rotor_map_2d
    monkeypatch.setattr(rotor_map_2d, "edgewise_rotor_map", lambda rotor: maps[rotor.radius_m])
    gains = guidance.TrackingGains()
    edge = guidance.Tracker(dataclasses.replace(ac, rotor_flow="edgewise"), gains)
    axial = guidance.Tracker(ac, gains)
    target = 2500.0
    omega_e = edge._speed_for_thrust(0, target, 90.0, (1.0, 20.0), 1.1)
    omega_a = axial._speed_for_thrust(0, target, 90.0, (1.0, 20.0), 1.1)
    assert float(lift.loads(omega_e, 1.0, 20.0, 1.1)[0]) == pytest.approx(target, rel=2e-3)
    assert omega_e < omega_a

    # the pitch authority of an edgewise aircraft bounds the lift rotors' thrust on the same maps:
    # at 20 m/s the rotor moment the pair could add is the edgewise maps' (more thrust at the
    # power limit: translational lift), not the axial maps'
    from evtol_planner.model.dynamics import ROTOR_GROUPS, STATE_NAMES
    from evtol_planner.pitch_authority import pitch_authority
    state, speeds = [20.0, 0.5, 0.03, 0.0, 0.0, 300.0], [80.0, 80.0, 100.0]
    from evtol_planner.plan import Plan
    plan = Plan(duration_s=1.0, control_points={g: [speeds[i]] * 2 for i, g in enumerate(ROTOR_GROUPS)},
                time_s=[0.0, 1.0], states={n: [state[i]] * 2 for i, n in enumerate(STATE_NAMES)},
                rotor_speed_rad_s={g: [speeds[i]] * 2 for i, g in enumerate(ROTOR_GROUPS)})
    on_edge = pitch_authority(dataclasses.replace(ac, rotor_flow="edgewise"), plan)
    on_axial = pitch_authority(ac, plan)
    assert on_edge["rotor_max_nm"][0] > on_axial["rotor_max_nm"][0]


@pytest.mark.parametrize("executable, failure", [("python", None), ("/bin/false", "ended with exit code 1"),
                                                 ("/nonexistent/python", "could not start")])
def test_a_table_split_over_processes_is_the_table_of_one(default_aircraft, monkeypatch, capsys, executable, failure):
    """The ψ columns march on their own, so a table tabulated in two processes (the first
    use on a machine with two cores) equals the table of one, bit for bit, and reports every
    χ row. Where the parts' processes fail (/bin/false) or cannot start, each part is marched
    in the caller with the same result, said in one line per part and no traceback."""
    import sys

    if executable != "python":
        monkeypatch.setattr(sys, "executable", executable)
    rotor = default_aircraft.lift_rotor
    psi, chi = np.linspace(-1.55, 1.55, 21), np.append(np.linspace(0.0, 1.5, 4), CHI_LIMIT_RAD)
    one = tabulate_edgewise_coefficients(rotor, rotor.radius_m, psi, chi)
    rows = []
    two = tabulate_edgewise_coefficients(rotor, rotor.radius_m, psi, chi, lambda done, total: rows.append((done, total)),
                                         workers=2)
    for a, b in zip(one, two):
        assert a.shape == (len(chi), len(psi)) and np.array_equal(a, b)
    err = capsys.readouterr().err
    if failure is None:
        assert rows == [(k, len(chi)) for k in range(1, len(chi) + 1)] and err == ""
    else:
        lines = err.strip().splitlines()
        assert len(lines) == 2 and all(failure in line for line in lines), err
        assert "Traceback" not in err
