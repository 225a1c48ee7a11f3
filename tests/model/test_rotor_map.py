"""Rotor maps (model/rotor_map.py): the reduction of the BEM to c_T(ψ), c_Q(ψ) is exact, the
fitted map reproduces the BEM over the transition envelope, the optimizer's map node has the
map's derivatives, and the on-disk cache round-trips."""
import casadi as ca
import numpy as np
import pytest

from evtol_planner.model import rotor_map as RM
from evtol_planner.model.bem import rotor_loads
from evtol_planner.model import symbolic as P
from evtol_planner.model.atmosphere import density_kg_m3
from evtol_planner.model.dynamics import rotor_axial_speeds_m_s


@pytest.mark.parametrize("which", ["lift", "cruise"])
def test_bem_loads_scale_with_speed_squared_at_a_fixed_advance_angle(default_aircraft, which):
    """The premise of the map: at a fixed ratio V_x/(ΩR) the canonical BEM loads scale with the
    square of the speeds (and with ρ), in attached flow, in the stalled low-advance-ratio
    region where the canonical root jumps, and in descent."""
    rotor = getattr(default_aircraft, f"{which}_rotor")
    omega = np.array([60.0, 120.0, 250.0, 30.0, 150.0])
    axial = np.array([0.5, 3.0, 20.0, -2.0, 45.0])
    base = rotor_loads(rotor, omega, axial, 1.2)
    for k in (0.37, 1.9):
        scaled = rotor_loads(rotor, k * omega, k * axial, 0.9)
        np.testing.assert_allclose(scaled.thrust_n, k**2 * 0.75 * base.thrust_n, rtol=1e-9)
        np.testing.assert_allclose(scaled.torque_nm, k**2 * 0.75 * base.torque_nm, rtol=1e-9)


@pytest.mark.parametrize("which, axial_range", [("lift", (-6.0, 6.0)), ("cruise", (0.0, 80.0))])
def test_map_reproduces_the_bem_over_the_transition_envelope(default_aircraft, which, axial_range):
    """Random operating points (Ω 5–400 rad/s, the rotor's axial inflow range in a transition):
    map loads against the numeric BEM. Where a station's canonical inflow angle jumps (a
    stalled inboard station's lower root ends in a fold: many of them for the cruise rotor at
    ψ ∈ (−0.03, 0.05), at its start of transition) c_T and c_Q step, and the fit smooths each
    step over about a knot spacing; elsewhere the map is the BEM to its fit accuracy."""
    rotor = getattr(default_aircraft, f"{which}_rotor")
    rotor_map = RM.rotor_map(rotor)
    rng = np.random.default_rng(7)
    omega = rng.uniform(5.0, 400.0, 3000)
    axial = rng.uniform(*axial_range, 3000)
    exact = rotor_loads(rotor, omega, axial, 1.2)
    thrust, torque, power = rotor_map.loads(omega, axial, 1.2)
    thrust_error = np.abs(thrust - exact.thrust_n) / np.abs(exact.thrust_n).max()
    torque_error = np.abs(torque - exact.torque_nm) / np.abs(exact.torque_nm).max()
    np.testing.assert_allclose(power, torque * omega, rtol=1e-12)
    # the jumps, from the BEM itself: a station's φ changes by > 0.01 rad between two table
    # samples 0.0025 rad of ψ apart
    psi_table = rotor_map.psi_rad
    speed = np.maximum(100.0, 4.0 * rotor.radius_m / np.cos(psi_table))
    phi = rotor_loads(rotor, speed * np.cos(psi_table) / rotor.radius_m, speed * np.sin(psi_table), 1.0).phi_rad
    jump_psi = psi_table[:-1][np.any(np.abs(np.diff(phi, axis=0)) > 0.01, axis=1)]
    psi = RM.advance_angle_rad(omega, axial, rotor.radius_m)
    near = np.min(np.abs(psi[:, None] - jump_psi[None, :]), axis=1) < 3 * RM.KNOT_STEP_RAD
    print(which, f"thrust error: median {np.median(thrust_error):.1e}, max {thrust_error.max():.1e}, "
          f"away from jumps {thrust_error[~near].max():.1e} ({near.sum()} of 3000 points near one)")
    assert np.median(thrust_error) < 1e-4 and np.median(torque_error) < 1e-4
    assert thrust_error[~near].max() < 2e-3 and torque_error[~near].max() < 2e-3   # cruise: 1.0e-3
    assert thrust_error.max() < 3e-2        # about half of the largest step
    if which == "lift":                     # its jumps are tiny: 1.2e-4 of the largest thrust
        assert thrust_error.max() < 2e-4


@pytest.mark.parametrize("which", ["lift", "cruise"])
def test_upper_torque_curve_bounds_the_table_and_is_the_fit_between_steps(default_aircraft, which):
    """c_Q⁺, the curve power limits are imposed on, is nowhere below the BEM table (to 1e-6
    of its largest value; measured 2.5e-5 cruise, 1.4e-5 lift) and is the fit itself on the
    smooth stretches (the median gap 3e-4 lift; cruise 2e-3, which steps on most of ψ < 0)."""
    rotor_map = RM.rotor_map(getattr(default_aircraft, f"{which}_rotor"))
    psi, table = rotor_map.psi_rad, rotor_map.torque_coefficient
    scale = np.abs(table).max()
    upper = rotor_map.upper_torque_coefficient(psi)
    fit = rotor_map.coefficients(psi)[1]
    print(which, "upper − table min", (upper - table).min() / scale, "upper − fit median", np.median(upper - fit) / scale)
    assert (upper - table).min() >= -1e-6 * scale
    assert np.median(upper - fit) <= (5e-4 if which == "lift" else 3e-3) * scale
    # in the cruise rotor's range of a transition past its stalled start (ψ 0.08–0.6) it hugs the fit
    attached = (psi > 0.08) & (psi < 0.6)
    if which == "cruise":
        assert np.abs(upper - fit)[attached].max() <= 1e-3 * scale


def test_map_node_has_the_maps_derivatives(default_aircraft):
    """The optimizer's map node (the maps' splines called in its graph) against finite
    differences of the numeric map: thrust and torque of every rotor, first and second
    derivatives with respect to (u, w, Ω)."""
    ac = default_aircraft
    maps = [RM.rotor_map(ac.lift_rotor)] * 2 + [RM.rotor_map(ac.cruise_rotor)]
    node = P.map_node_function(ac, maps)
    radii = (ac.lift_rotor.radius_m, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m)
    p = [ac.mass_kg, radii[0], radii[2]]
    x, om = ca.SX.sym("x", 6), ca.SX.sym("om", 3)
    v = ca.vertcat(x[0], x[1], om)
    out = node(state=x, omega=om, p=p)
    loads = ca.vertcat(out["thrust"], out["torque"])
    fn = ca.Function("f", [x, om], [loads, ca.jacobian(loads, v)])

    def numeric(vv):
        state = np.array([vv[0], vv[1], 0.02, 0.0, 50.0, 100.0])
        rho = float(density_kg_m3(100.0))
        axial = rotor_axial_speeds_m_s(vv[0], vv[1])
        out = [m.loads(o, a, rho) for m, o, a in zip(maps, vv[2:], axial)]
        return np.array([o[0] for o in out] + [o[1] for o in out]).ravel(), state

    v0 = np.array([18.0, -0.8, 95.0, 80.0, 210.0])
    values, state0 = numeric(v0)
    sym_values, jac = (np.array(a) for a in fn(state0, v0[2:]))
    np.testing.assert_allclose(sym_values.ravel(), values, rtol=1e-12)
    step = 1e-5 * np.maximum(1.0, np.abs(v0))
    fd = np.stack([(numeric(v0 + step[i] * np.eye(5)[i])[0] - numeric(v0 - step[i] * np.eye(5)[i])[0]) / (2 * step[i])
                   for i in range(5)], axis=1)
    assert np.abs(jac - fd).max() <= 1e-5 * np.abs(fd).max()
    # second derivatives: the node's Jacobian at shifted points vs its own Hessian at v0
    hess = ca.Function("h", [x, om], [ca.jacobian(ca.vec(ca.jacobian(loads, v)), v)])
    h0 = np.array(hess(state0, v0[2:]))

    def jac_at(vv):
        state = np.array([vv[0], vv[1], 0.02, 0.0, 50.0, 100.0])
        return np.array(fn(state, vv[2:])[1]).ravel(order="F")

    fd2 = np.stack([(jac_at(v0 + step[i] * np.eye(5)[i]) - jac_at(v0 - step[i] * np.eye(5)[i])) / (2 * step[i])
                    for i in range(5)], axis=1)
    assert np.abs(h0).max() > 0
    assert np.abs(h0 - fd2).max() <= 1e-4 * np.abs(fd2).max()


def test_map_cache_round_trip_and_a_corrupt_file_is_rebuilt(default_aircraft, tmp_path, monkeypatch):
    monkeypatch.setenv("EVTOL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(RM, "_MAPS", {})
    rotor = default_aircraft.cruise_rotor
    built = RM.rotor_map(rotor, 1.3)
    files = list(tmp_path.glob("rotor_map_*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp*"))
    monkeypatch.setattr(RM, "_MAPS", {})
    loaded = RM.rotor_map(rotor, 1.3)
    assert loaded is not built
    np.testing.assert_array_equal(loaded.thrust_coefficient, built.thrust_coefficient)
    files[0].write_bytes(b"not a numpy archive")
    monkeypatch.setattr(RM, "_MAPS", {})
    rebuilt = RM.rotor_map(rotor, 1.3)
    np.testing.assert_array_equal(rebuilt.torque_coefficient, built.torque_coefficient)
    # another radius is another map (solidity changes: chord is kept when the blade is scaled)
    other = RM.rotor_map(rotor, 1.5)
    assert len(list(tmp_path.glob("rotor_map_*.npz"))) == 2
    assert not np.allclose(other.thrust_coefficient, built.thrust_coefficient, rtol=1e-3)


def test_the_point_data_node_has_the_spline_nodes_values_and_derivatives(default_aircraft):
    """The collocation's map node takes the maps as point data (each spline's value, slope
    and curvature at the point's ψ, compiled, held constant when differentiated): its values,
    Jacobian and Hessian at a point equal those of the node that calls the splines in its
    graph, at points where the lift rotors turn slowly in forward flight and in hover."""
    from evtol_planner.ocp.rotor_models import RotorMapModel
    ac = default_aircraft
    model = RotorMapModel(ac)
    p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
    x, om, q = ca.SX.sym("x", 6), ca.SX.sym("om", 3), ca.SX.sym("q", model.data_rows)
    v = ca.vertcat(x, om)

    def derivatives(out):
        y = ca.vertcat(out["xdot"], out["power"], out["upper_power"])
        return [y, ca.jacobian(y, v), ca.hessian(ca.sum1(y), v)[0]]
    taylor = ca.Function("t", [x, om, q], derivatives(model.node(state=x, omega=om, p=p, q=q, elevator=0)))
    spline = ca.Function("s", [x, om], derivatives(model.spline_node(state=x, omega=om, p=p, elevator=0)))
    for state, omega in (([20.0, -1.5, 0.05, 0.01, 80.0, 300.0], [8.0, 5.0, 110.0]),
                         ([0.5, 0.1, 0.0, 0.0, 0.0, 300.0], [48.0, 48.0, 30.0])):
        data = model.data(state, omega, p)
        for a, b in zip(taylor(state, omega, data), spline(state, omega)):
            a, b = np.array(a), np.array(b)
            assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max())
        # and the data are held: the compiled function's derivatives are zero
        jac = ca.Function("j", [x, om], [ca.jacobian(model.data(x, om, p), v)])
        assert np.abs(np.array(jac(state, omega))).max() == 0.0
