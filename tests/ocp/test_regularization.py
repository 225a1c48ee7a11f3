"""The regularization R (ocp/regularization.py): the bending energy by hand, its scaling into
the NLP, and what it buys: one optimum whatever the start, at an energy cost below 0.01 %."""
import numpy as np
import pytest

from evtol_planner.ocp.cache import ProblemCache
from evtol_planner.ocp.layout import Layout
from evtol_planner.ocp.problem import TransitionProblem
from evtol_planner.ocp.regularization import ENERGY_SCALE_J, NO_REGULARIZATION, Regularization
from evtol_planner.ocp.splines import curvature_gram_matrix, natural_spline_matrix
from evtol_planner.plan import plan_from_solution
from evtol_planner.request import PlanRequest, resolve_request


def test_bending_energy_of_a_hat_by_hand():
    """Natural cubic spline through (0, 0), (½, 1), (1, 0): s'' is 0 at the ends and
    M = −3/h² = −12 at the middle (the spline's moment equation (2h/3) M = −2/h), linear in
    between, so ∫₀¹ s''² dτ = 2 · (h/3) · 144 = 48. A straight line does not bend."""
    c = np.array([0.0, 1.0, 0.0])
    assert c @ curvature_gram_matrix(3) @ c == pytest.approx(48.0, rel=1e-12)
    line = np.linspace(2.0, 5.0, 7)
    assert abs(line @ curvature_gram_matrix(7) @ line) < 1e-9


def test_nlp_term_is_the_stated_r():
    """½ zᵀ H z · σ_E (what IPOPT minimizes) equals R = w_Ω Σ ∫ s''² + w_T T² of the same z."""
    layout = Layout(control_points=5, points=9, state_points=9)
    reg = Regularization(2e-3, 7.0)
    z = np.random.default_rng(5).normal(size=layout.size)
    v = layout.split(z)
    assert 0.5 * z @ (reg.hessian(layout) @ z) * ENERGY_SCALE_J == pytest.approx(
        reg.value_j(v["controls"], v["duration"]), rel=1e-12)
    with pytest.raises(ValueError, match="curvature_weight_j_per_rad2_s2"):
        Regularization(-1.0)


def test_nominal_energy_moves_below_0_01_percent_and_r_is_reported(default_aircraft):
    ac = default_aircraft
    req = resolve_request(PlanRequest(), ac)
    free = TransitionProblem(ac, regularization=NO_REGULARIZATION).solve(req)
    sol = ProblemCache(ac).solve(PlanRequest())
    assert free.success and sol.success
    print(f"E {free.energy_j:.1f} → {sol.energy_j:.1f} J, R {sol.regularization_j:.1f} J")
    assert abs(sol.energy_j / free.energy_j - 1) < 1e-4
    assert free.regularization_j == 0.0 and sol.regularization_j > 0.0
    reported = plan_from_solution(sol, ac).regularization
    assert reported["value_j"] == sol.regularization_j
    assert reported["relative_to_energy"] == pytest.approx(sol.regularization_j / sol.energy_j)


def _profiles(solution, tau):
    return natural_spline_matrix(solution.control_points_rad_s.shape[1], tau) @ solution.control_points_rad_s.T


def test_the_optimum_is_the_same_from_every_start(default_aircraft):
    """N = 22 (where the lift rotors' idle speeds are free enough that, without R, optima
    from different starts are percent apart): from the initial guess and warm-started from the
    N = 20 and N = 24 optima, the rotor-speed profiles agree to 0.3 % and T to 10 ms."""
    ac = default_aircraft
    tau = np.linspace(0.0, 1.0, 501)
    problems = {n: TransitionProblem(ac, n) for n in (20, 22, 24)}
    requests = {n: resolve_request(PlanRequest(num_control_points=n), ac) for n in problems}
    seeds = {n: problems[n].solve(requests[n]) for n in (20, 24)}
    runs = [problems[22].solve(requests[22])] + [
        problems[22].solve(requests[22], initial_z=problems[22].warm_start_from(n, seeds[n].z)) for n in (20, 24)]
    assert all(s.success for s in runs), [s.attempts for s in runs]
    ref = _profiles(runs[0], tau)
    for s in runs[1:]:
        difference = np.linalg.norm(_profiles(s, tau) - ref) / np.linalg.norm(ref)
        print(f"T {s.duration_s:.4f} vs {runs[0].duration_s:.4f} s, profiles {100 * difference:.3f} % apart")
        assert difference < 3e-3
        assert abs(s.duration_s - runs[0].duration_s) < 0.01
