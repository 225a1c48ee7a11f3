"""The simulator's compiled edgewise step (evtol_planner/sim/edgewise_kernel.py) integrates the same
azimuthal BEM as the numeric model (model/edgewise.py): its CasADi form at a point, and whole
flights of both simulators."""
import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from evtol_planner.model.aircraft import evaluate_model
from evtol_planner.plan import read_plan
from evtol_planner.model.environment import Environment
from evtol_planner.model.symbolic import edgewise_node_function
from evtol_planner.sim.edgewise_kernel import inflow_vector
from evtol_planner.sim.simulator import Simulator

PLAN = Path(__file__).resolve().parents[1] / "data" / "plan_default_collocation.json"   # a frozen default plan

# (state u, w, θ, q, x, h; rotor speeds; environment): hover at V_e = 0, forward flight with
# the cruise rotor at incidence, a stopped cruise rotor, and a wind with model mismatch
POINTS = [
    ([0.0, 0.0, 0.0, 0.0, 0.0, 300.0], [102.0, 102.5, 0.0], None),
    ([20.0, 1.0, 0.05, 0.0, 0.0, 300.0], [90.0, 95.0, 60.0], None),
    ([35.0, -2.0, 0.08, 0.01, 0.0, 310.0], [40.0, 42.0, 110.0], None),
    ([12.0, 0.5, -0.02, 0.0, 0.0, 290.0], [100.0, 98.0, 80.0],
     Environment(wind_x_m_s=-4.0, wind_h_m_s=1.5, mass_factor=1.03, thrust_factor=(0.97, 1.02, 1.0),
                 power_factor=(1.05, 1.0, 0.98))),
]


def _env_vector(env):
    if env is None:
        return np.array([0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    return np.array([env.wind_x_m_s, env.wind_h_m_s, env.mass_factor, *env.thrust_factor, *env.power_factor])


@pytest.mark.parametrize("index", range(len(POINTS)))
def test_the_casadi_form_is_the_numeric_model(default_aircraft, index):
    """At the numeric model's annulus solution, both CasADi forms (the unrolled one and the
    kernel's, every element at once with the table polar's pieces found by index) meet the
    balances and give its ẋ, loads and H-forces."""
    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    state, speeds, env = (np.array(POINTS[index][0]), np.array(POINTS[index][1]), POINTS[index][2])
    out = evaluate_model(ac, state, speeds, environment=env)
    p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
    args = dict(state=state, omega=speeds, inflow=inflow_vector(out.phi_rad), p=p, elevator=0.0,
                env=_env_vector(env))
    plain = edgewise_node_function(ac, environment=True)(**args)
    vector = edgewise_node_function(ac, environment=True, vectorized=True)(**args)
    for node in (plain, vector):
        assert float(ca.mmax(ca.fabs(node["residual"]))) < 1e-9   # the numeric Newton's 1e-10, over the same scale
        for name, expected in (("thrust", out.rotor_thrust_n), ("torque", out.rotor_torque_nm),
                               ("power", out.rotor_power_w), ("h_force", out.rotor_h_force_n)):
            got = np.array(node[name]).ravel()
            assert np.allclose(got, expected, rtol=1e-9, atol=1e-9), (name, got, expected)
        assert np.allclose(np.array(node["xdot"]).ravel(), out.derivative, rtol=1e-9, atol=1e-9)
    if index == 0:
        assert np.allclose(out.rotor_h_force_n, 0.0)       # no edgewise stream in hover: no H
    else:
        assert np.all(np.abs(out.rotor_h_force_n[:2]) > 1.0)


def test_compiled_quasi_steady_steps_fly_as_the_numeric_model(default_aircraft):
    """The nominal plan's first 1.5 s (lift rotors at hover speed, the cruise rotor spinning,
    u 0.1 → 2.3 m/s, where stalled inboard annuli have folds) flown by both simulators, at
    200 Hz: the compiled steps (Newton on the annulus unknowns, re-seeded from the numeric
    inflow where a solution vanished) land on the numeric model's trajectory. Not to
    rounding: where a stalled inboard annulus has several solutions, the kernel stays on the
    one it is on and the numeric model continues from the axial solution at every call (below
    0.2 rad of edgewise angle), so their loads there differ (measured: u −1.1e-3 m/s, h −3e-6 m
    after 1.5 s). Each step's physics is the numeric model's (the test above)."""
    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    from evtol_planner.ocp.resimulate import schedule_from_plan

    schedule = schedule_from_plan(read_plan(PLAN))
    speeds = schedule(np.arange(0.0, 1.5, 1 / 200))
    runs = {}
    for compiled in (True, False):
        sim = Simulator(ac, step_s=1 / 200, compiled=compiled, edgewise_inflow="quasi_steady")
        for s in speeds:
            sim.set_rotor_speeds(s)
            sim.step()
        runs[compiled] = (sim.sim.state.copy(), sim.sim.energy_j, sim.fallback_steps, sim.last_outputs)
    (x_c, e_c, fallbacks, out_c), (x_n, e_n, _, out_n) = runs[True], runs[False]
    print("state diff", x_c - x_n, "energy rel", (e_c - e_n) / e_n, "fallbacks", fallbacks)
    assert x_n[0] > 2.0                           # it flew: the lift rotors see an edgewise stream
    assert abs(x_c[0] - x_n[0]) <= 5e-4 * x_n[0]
    assert np.all(np.abs(x_c[1:4] - x_n[1:4]) <= 2e-4) and abs(x_c[5] - x_n[5]) <= 1e-4
    assert abs(e_c - e_n) <= 1e-4 * e_n
    assert fallbacks <= 3                         # nearly every step compiled (numeric: 300)
    assert np.allclose(out_c.rotor_h_force_n, out_n.rotor_h_force_n, rtol=1e-3)     # measured 2.2e-4


def test_a_numeric_step_with_an_unsolved_annulus_is_counted(default_aircraft):
    """Where the lift rotors fly at u 23.3 m/s and 77 rad/s in the nominal transition (edgewise
    angle 0.19 rad), a stalled inboard annulus's balances have no solution that Newton meets
    from the axial one: ``evaluate_model`` says so (``converged``), and a numeric step there is
    counted in ``unconverged_steps``; in hover every annulus is solved."""
    from evtol_planner.model.aircraft import hover_trim
    from evtol_planner.sim.simulator import SimState

    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    state = np.array([23.326, 0.611, 0.059, 0.044, 90.5, 104.096])
    speeds = np.array([77.06, 77.14, 108.66])
    cold = evaluate_model(ac, state, speeds)
    assert not cold.converged
    omega = hover_trim(ac)[0]
    assert evaluate_model(ac, ac.initial_state(), [omega, omega, 0.0]).converged
    sim = Simulator(ac, compiled=False)
    sim.step()
    assert sim.unconverged_steps == 0
    sim.sim = SimState(1.0, state, 0.0)
    sim.set_rotor_speeds(speeds)
    sim._phi = None                   # a cold start, as the first evaluation at a state
    sim.step()
    assert sim.unconverged_steps == 1
    # the dynamic inflow steps on from there, compiled: its lag carries the annulus over
    dyn = Simulator(ac)
    dyn.sim = SimState(1.0, state, 0.0)
    dyn.set_rotor_speeds(speeds)
    for _ in range(40):
        dyn.step()
    assert dyn.fallback_steps == 0 and np.all(np.isfinite(dyn.sim.state))
    # 0.2 s on, u has moved as the numeric model's u̇ there says (measured 0.351 m/s against 0.2 u̇)
    assert abs(dyn.sim.state[0] - state[0] - 0.2 * cold.derivative[0]) < 0.05, (dyn.sim.state[0], cold.derivative[0])


def test_the_annulus_apparent_mass_is_the_disk_s(default_aircraft):
    """∫ m' dr over each rotor's own quadrature is (8/3) R (R² − R_hub²): Lamb's (8/3) ρR³ of a
    disk (Pitt–Peters's uniform mode) spread by area, less the hub's share. Within 1 %: the
    quadrature is the loads', whose ends at the hub and tip carry zero load, and m' is not
    zero there (measured −0.37 %)."""
    from evtol_planner.model.bem import station_geometry
    from evtol_planner.model.edgewise import annulus_apparent_mass_m2

    for rotor in (default_aircraft.lift_rotor, default_aircraft.cruise_rotor):
        geom = station_geometry(rotor)
        got = float(np.sum(annulus_apparent_mass_m2(geom) * geom.weight))
        radius, hub = rotor.radius_m, rotor.hub_radius_m
        assert got == pytest.approx(8.0 / 3.0 * radius * (radius**2 - hub**2), rel=1e-2)


@pytest.mark.parametrize("index", range(1, len(POINTS)))
def test_the_dynamic_inflow_settles_on_the_quasi_steady_solution(default_aircraft, index):
    """At a fixed flight state the dynamic inflow (edgewise.inflow_rates) started 20 % off the
    numeric model's annulus solution returns to it: f(z*) = 0 is its equilibrium, every
    eigenvalue of ∂ż/∂z there has a negative real part (stable), and integrated over 8 s
    (CVODES) the loads are the numeric model's."""
    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    state, speeds, env = (np.array(POINTS[index][0]), np.array(POINTS[index][1]), POINTS[index][2])
    out = evaluate_model(ac, state, speeds, environment=env)
    z_star = inflow_vector(out.phi_rad)
    node = edgewise_node_function(ac, environment=True, vectorized=True)
    p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
    solved = np.tile((z_star[:len(z_star) // 2] != 0) | (z_star[len(z_star) // 2:] != 0), 2).astype(float)
    z = ca.MX.sym("z", len(z_star))
    at = node(state=state, omega=speeds, inflow=z, p=p, elevator=0.0, env=_env_vector(env))
    rate = solved * at["inflow_rate"]
    rates = ca.Function("rates", [z], [rate, ca.jacobian(rate, z)])
    r0, jac = (np.array(a) for a in rates(z_star))
    assert np.max(np.abs(r0)) < 1e-6                      # m/s²: the balances' 1e-10, over m'
    keep = solved.astype(bool)
    eigenvalues = np.linalg.eigvals(jac[np.ix_(keep, keep)])
    assert np.all(eigenvalues.real < 0), eigenvalues.real.max()
    flow = ca.integrator("inflow", "cvodes", {"x": z, "ode": rate}, 0.0, 8.0, {"abstol": 1e-10, "reltol": 1e-10})
    z_end = np.array(flow(x0=np.where(keep, 0.8 * z_star, z_star))["xf"]).ravel()
    settled = node(state=state, omega=speeds, inflow=z_end, p=p, elevator=0.0, env=_env_vector(env))
    for name, expected in (("thrust", out.rotor_thrust_n), ("torque", out.rotor_torque_nm),
                           ("h_force", out.rotor_h_force_n)):
        got = np.array(settled[name]).ravel()
        assert np.allclose(got, expected, rtol=1e-6, atol=1e-6), (name, got, expected)


def test_the_dynamic_inflow_flies_the_transition_start_compiled(default_aircraft):
    """The nominal plan's first 1.5 s flown with the dynamic inflow (the simulator's default):
    every step compiled (no retry, no numeric step, where the quasi-steady kernel needs both),
    and the flight close to the quasi-steady one; the lag of the inflow behind the spin-up
    costs a little speed (measured: u −0.041 m/s, −0.9 %; h −2.1 mm; energy −0.21 %). A bad
    ``edgewise_inflow`` is refused, naming the field and its choices."""
    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    from evtol_planner.ocp.resimulate import schedule_from_plan

    schedule = schedule_from_plan(read_plan(PLAN))
    speeds = schedule(np.arange(0.0, 1.5, 1 / 200))
    runs = {}
    for inflow in ("dynamic", "quasi_steady"):
        sim = Simulator(ac, step_s=1 / 200, edgewise_inflow=inflow)
        for s in speeds:
            sim.set_rotor_speeds(s)
            sim.step()
        runs[inflow] = sim
    dyn, qs = runs["dynamic"], runs["quasi_steady"]
    x_d, x_q = dyn.sim.state, qs.sim.state
    print("dynamic - quasi-steady", x_d - x_q, "energy rel", dyn.sim.energy_j / qs.sim.energy_j - 1)
    assert dyn.fallback_steps == 0 and dyn._edgewise_steps.retried_steps == 0
    assert qs._edgewise_steps.retried_steps > 0           # where the quasi-steady kernel retries
    assert -0.02 * x_q[0] < x_d[0] - x_q[0] < 0.0          # the lag: a little slower, not faster
    assert abs(x_d[5] - x_q[5]) < 0.01 and abs(dyn.sim.energy_j / qs.sim.energy_j - 1) < 5e-3
    with pytest.raises(ValueError, match="edgewise_inflow.*dynamic.*quasi_steady"):
        Simulator(ac, edgewise_inflow="pitt")
