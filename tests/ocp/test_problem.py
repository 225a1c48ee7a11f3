"""The optimum: constraints hold, η is consistent, and an adaptive re-simulation reproduces it."""

import numpy as np
import pytest
from helpers import RESIM_TOL, RESIM_TOL_COARSE

from evtol_planner.ocp.cache import ProblemCache
from evtol_planner.request import PlanRequest, RequestError, resolve_request
from evtol_planner.ocp.resimulate import compare, resimulate, schedule_from_plan
from evtol_planner.plan import plan_from_solution


_CACHES = {}


@pytest.fixture(scope="module")
def solved(paper_aircraft):
    cache = ProblemCache(paper_aircraft)
    sol = cache.solve(PlanRequest(num_control_points=6, intervals=40))
    _CACHES["paper"] = cache
    return paper_aircraft, sol, plan_from_solution(sol, paper_aircraft)


def test_ipopt_converged_and_constraints_hold(solved):
    ac, sol, plan = solved
    assert sol.success and sol.status == "Solve_Succeeded"
    lim, tol = ac.limits, 1e-6
    p = sol.power_w
    assert p[:, :2].max() <= lim.lift_power_max_w * (1 + tol) and p[:, :2].min() >= -tol * lim.lift_power_max_w
    assert p[:, 2].max() <= lim.cruise_power_max_w * (1 + tol)
    assert np.abs(sol.states[:, 2]).max() <= lim.pitch_max_rad + tol
    assert abs(sol.states[-1, 5] - sol.states[0, 5]) < 1e-6          # h_f = h_0
    assert abs(sol.states[-1, 3]) < 1e-9                               # q_f = 0
    assert plan.final_speed_m_s >= 45.0 - 1e-6
    assert abs(p[-1, 0]) < 1e-3 and abs(p[-1, 1]) < 1e-3              # final lift power = 0
    assert sol.rotor_model == "map" and plan.rotor_model == "map"   # the default
    assert np.all(sol.rotor_speed_rad_s >= -1e-6)   # bound, within IPOPT bound tolerance


def test_efficiency_by_hand_from_the_states(solved):
    """Eq 25 written out: the earth-frame speed from (u, w, θ) (eqs 5–6), ΔKE + ΔPE over E."""
    ac, sol, plan = solved
    u, w, th = (np.array(plan.states[k]) for k in ("u_m_s", "w_m_s", "theta_rad"))
    h = np.array(plan.states["h_m"])
    speed_sq = (u * np.cos(th) + w * np.sin(th)) ** 2 + (u * np.sin(th) - w * np.cos(th)) ** 2
    m, g = ac.mass_kg, ac.gravity_m_s2
    eta = (0.5 * m * (speed_sq[-1] - speed_sq[0]) + m * g * (h[-1] - h[0])) / plan.energy_j
    assert plan.efficiency == pytest.approx(eta, rel=1e-9)


def test_resimulation_reproduces_the_plan(solved):
    """DOP853 at rtol 1e-7 through the numeric model (bracketed BEM, not the NLP's lifted
    angles; RESIM_TOL): the Hermite–Simpson optimum holds up. Bound: 0.1 % in energy and final speed,
    0.1 m in final altitude (the product promises 0.5 % / 0.5 m for the default transcription)."""
    ac, sol, plan = solved
    resim = resimulate(ac, schedule_from_plan(plan), plan.duration_s, sol.states[0], **RESIM_TOL)
    cmp = compare(plan, resim, ac)
    print({k: cmp[k] for k in ("energy_rel_diff", "final_speed_rel_diff", "final_altitude_diff_m")})
    assert abs(cmp["energy_rel_diff"]) < 1e-3
    assert abs(cmp["final_speed_rel_diff"]) < 1e-3
    assert abs(cmp["final_altitude_diff_m"]) < 0.1
    # the constraints hold along the flown trajectory, not only at the model points
    assert cmp["violations"]["pitch_rad"] < 1e-3
    assert cmp["violations"]["cruise_power_w"] < 1e-3 * ac.limits.cruise_power_max_w


@pytest.mark.parametrize("group, knot, step_rad_s", [(2, 1, -0.5), (0, 2, 0.5), (1, 3, -0.5), (2, 4, 0.5)])
def test_optimum_is_a_minimum_under_pinned_controls(solved, group, knot, step_rad_s):
    """Pin one control point 0.5 rad/s away from the optimum and re-optimize everything else
    (warm start): E never drops below E*. The directions are feasible ones: the
    cruise rotor runs at its power limit early on, so +0.5 rad/s there has no feasible point."""
    ac, sol, plan = solved
    problem = _CACHES["paper"].get(sol.request)
    value = sol.control_points_rad_s[group, knot] + step_rad_s
    pinned = problem.solve(sol.request, initial_z=sol.z, fixed_control_points={(group, knot): value})
    assert pinned.success, pinned.attempts
    assert pinned.control_points_rad_s[group, knot] == pytest.approx(value, abs=1e-9)
    objective = sol.energy_j + sol.regularization_j
    assert pinned.energy_j + pinned.regularization_j >= objective * (1 - 1e-7)
    print(f"group {group} knot {knot} {step_rad_s:+.0f} rad/s: E {pinned.energy_j / sol.energy_j - 1:+.2e} relative")


@pytest.mark.parametrize("field, value", [("final_speed_m_s", float("nan")), ("final_speed_m_s", -3.0),
                                          ("num_control_points", 3), ("num_control_points", 97),
                                          ("mass_kg", float("inf")), ("lift_rotor_diameter_m", 50.0)])
def test_bad_requests_name_the_field(paper_aircraft, field, value):
    with pytest.raises(RequestError) as exc:
        resolve_request(PlanRequest(**{field: value}), paper_aircraft)
    assert field in str(exc.value) and "allowed range" in str(exc.value)


def test_default_aircraft_plan_flies_as_planned_through_the_full_bem(default_aircraft):
    """The stalling polar gives the cruise rotor several BEM roots at low speed, and the
    canonical one (the numeric model's) jumps where a stalled station's root ends in a fold;
    the map has it built in, its steps smoothed. The plan re-simulates through the full BEM
    at every station. 20 intervals."""
    ac = default_aircraft
    sol = ProblemCache(ac).solve(PlanRequest(intervals=20))
    assert sol.success, sol.attempts
    plan = plan_from_solution(sol, ac)
    resim = resimulate(ac, schedule_from_plan(plan), plan.duration_s, sol.states[0], **RESIM_TOL_COARSE)
    cmp = compare(plan, resim, ac)
    print(sol.attempts, {k: cmp[k] for k in ("energy_rel_diff", "final_speed_rel_diff", "final_altitude_diff_m")})
    assert abs(cmp["energy_rel_diff"]) < 5e-3
    assert abs(cmp["final_speed_rel_diff"]) < 5e-3
    assert abs(cmp["final_altitude_diff_m"]) < 0.5


def test_paper_march_with_the_map_is_one_problem_per_diameter_and_reports_its_error(paper_aircraft):
    """The paper's explicit-midpoint march on the map (its 30 steps, 8 knots): it converges, holds
    its constraints at the march points, and its coarse steps show in the re-simulation (stated,
    not hidden: measured +0.009 % energy, −0.22 % speed, +0.32 m; 12 steps diverge).
    A request with another rotor diameter gets its own march (the maps are baked into its
    graph), and a march asked for a diameter it was not built for refuses, naming the field."""
    cache = ProblemCache(paper_aircraft)
    sol = cache.solve(PlanRequest(transcription="paper"))
    assert sol.success, sol.attempts
    lim = paper_aircraft.limits
    assert sol.power_w[:, 2].max() <= lim.cruise_power_max_w * (1 + 1e-6)
    assert np.abs(sol.states[:, 2]).max() <= lim.pitch_max_rad + 1e-6
    plan = plan_from_solution(sol, paper_aircraft)
    cmp = compare(plan, resimulate(paper_aircraft, schedule_from_plan(plan), plan.duration_s, sol.states[0],
                                   **RESIM_TOL), paper_aircraft)
    print({k: cmp[k] for k in ("energy_rel_diff", "final_speed_rel_diff", "final_altitude_diff_m")})
    assert abs(cmp["final_altitude_diff_m"]) > 0.1          # the march is coarse: 0.32 m
    assert abs(cmp["energy_rel_diff"]) < 1e-3 and abs(cmp["final_speed_rel_diff"]) < 5e-3
    assert abs(cmp["final_altitude_diff_m"]) < 0.5
    other = resolve_request(PlanRequest(transcription="paper", cruise_rotor_diameter_m=3.0), paper_aircraft)
    march = cache.get(sol.request)
    assert cache.get(other) is not march and cache.get(sol.request) is march
    with pytest.raises(RequestError) as exc:
        march.solve(other)
    assert "cruise_rotor_diameter_m" in str(exc.value)


# The shipped nominal plans, pinned (benchmarks/reproduction.py, docs/reproduction.md): a 1 %
# change of any model term moves E by more than these tolerances (tests/mutants.py shows it)
NOMINAL = {"default": (14.6314e6, 17.26, 41), "paper_code": (17.2270e6, 20.27, 42)}
NOMINAL_BATTERY_ENERGY_J = {"default": 17.3307e6, "paper_code": None}   # the objective with a powertrain


@pytest.mark.parametrize("config", ["default", "paper_code"])
def test_nominal_plans_are_pinned_and_the_default_one_flies_as_planned(config, default_aircraft, paper_aircraft):
    """The 60-interval plans users get: E (and the default's battery energy) within 2e-4, T
    within 0.02 s, IPOPT iterations within ±3 of the pinned values; the default plan
    re-simulates through the full BEM within 0.05 % in shaft and battery energy and final
    speed and 0.05 m in final altitude (measured +0.0007 % in shaft energy, −0.004 %, +0.008 m)."""
    ac = default_aircraft if config == "default" else paper_aircraft
    energy, duration, iterations = NOMINAL[config]
    sol = ProblemCache(ac).solve(PlanRequest())
    assert sol.success, sol.attempts
    print(config, sol.energy_j, sol.duration_s, sol.iterations)
    assert sol.energy_j == pytest.approx(energy, rel=2e-4)
    assert sol.duration_s == pytest.approx(duration, abs=0.02)
    assert abs(sol.iterations - iterations) <= 3
    battery = NOMINAL_BATTERY_ENERGY_J[config]
    assert (ac.powertrain is None) == (battery is None)
    if battery is not None:
        assert sol.electrical_energy_j == pytest.approx(battery, rel=2e-4)
    if config == "default":
        plan = plan_from_solution(sol, ac)
        cmp = compare(plan, resimulate(ac, schedule_from_plan(plan), plan.duration_s, sol.states[0], **RESIM_TOL),
                      ac)
        print({k: cmp[k] for k in ("energy_rel_diff", "final_speed_rel_diff", "final_altitude_diff_m")})
        assert abs(cmp["energy_rel_diff"]) < 5e-4 and abs(cmp["final_speed_rel_diff"]) < 5e-4
        assert abs(cmp["electrical_energy_rel_diff"]) < 5e-4
        assert abs(cmp["final_altitude_diff_m"]) < 0.05


def test_the_spline_refinement_converges_and_the_default_is_the_papers_size(default_aircraft):
    """docs/model.md "Control refinement": N = 48 uniform knots lie within 0.1 % of a spline with
    more knots than the 60 transcription intervals (N = 96; measured +0.009 %), never below it
    by more than the solver's tolerance; the default N = 8 (the paper's) is over 3 % above
    (measured +3.6 %)."""
    cache = ProblemCache(default_aircraft)
    default = cache.solve(PlanRequest())
    refined = cache.solve(PlanRequest(num_control_points=48))
    fine = cache.solve(PlanRequest(num_control_points=96))
    assert default.success and refined.success and fine.success
    assert default.request.num_control_points == 8
    gap = refined.energy_j / fine.energy_j - 1
    print(f"N=8 {default.energy_j:.1f} J, N=48 {refined.energy_j:.1f} J, N=96 {fine.energy_j:.1f} J, "
          f"gap {gap:+.4%}, N=8 {default.energy_j / fine.energy_j - 1:+.3%}")
    assert -1e-5 <= gap <= 1e-3
    assert default.energy_j / fine.energy_j - 1 > 0.03


def test_the_default_spline_size_by_config_transcription_and_intervals(default_aircraft, paper_aircraft):
    """mission.control_points (8 in the shipped configs), the paper's 8 for its march, never more
    knots than intervals; an explicit request wins; a config outside [4, 96] is refused naming
    the field."""
    from dataclasses import replace

    from evtol_planner.config import ConfigError, aircraft_from_dict, read_config, DEFAULT_CONFIG
    assert resolve_request(PlanRequest(), default_aircraft).num_control_points == 8
    assert resolve_request(PlanRequest(), paper_aircraft).num_control_points == 8
    large = replace(default_aircraft, mission=replace(default_aircraft.mission, control_points=48))
    assert resolve_request(PlanRequest(), large).num_control_points == 48
    assert resolve_request(PlanRequest(transcription="paper"), large).num_control_points == 8
    assert resolve_request(PlanRequest(intervals=20), large).num_control_points == 20
    assert resolve_request(PlanRequest(num_control_points=12, intervals=10), large).num_control_points == 12
    data = read_config(DEFAULT_CONFIG)
    data["mission"] = {**data["mission"], "control_points": 200}
    with pytest.raises(ConfigError, match=r"control_points.*\[4, 96\]"):
        aircraft_from_dict(data, "bad.yaml", DEFAULT_CONFIG.parent)
