"""Study sweeps: the same code path on a real Dask LocalCluster (loopback) and locally,
incremental JSON, resume, and the refinement metric."""
import json

import numpy as np
import pytest

from evtol_planner.studies import paper as S
from evtol_planner.studies.sweep import run_sweep


def test_refinement_sweep_on_a_local_dask_cluster_then_resume(tmp_path):
    import distributed      # a pinned dependency: a missing install must fail, not skip
    out = tmp_path / "refinement.json"
    tasks = S.refinement_tasks([4, 6], intervals=20)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        records = run_sweep(tasks, point_fn=S.solve_point, out_path=out, scheduler=cluster.scheduler_address,
                              summary_fn=S.refinement_summary, study="refinement")
    assert [r["control_points"] for r in records] == [4, 6]
    assert all(r["success"] for r in records), [r["status"] for r in records]
    saved = json.loads(out.read_text())
    assert saved["complete"] and len(saved["results"]) == 2
    summary = saved["summary"]
    assert summary["metric"] == S.METRIC and summary["datum_control_points"] == 6
    errors = summary["errors"]
    assert errors["N=6"] is None and 0 < errors["N=4"] < 1
    # resume: every point is on file, nothing is solved again (the records are the saved ones)
    again = run_sweep(tasks, point_fn=S.solve_point, out_path=out, workers=1, resume=True, study="refinement")
    assert [r["wall_s"] for r in again] == [r["wall_s"] for r in saved["results"]]


def test_refinement_error_is_the_stated_relative_l2_norm():
    """By hand: a datum with constant profiles c and a candidate at 1.1 c has error 0.1."""
    datum = {"key": "N=6", "control_points": 6, "success": True, "energy_j": 2.0,
             "control_points_rad_s": np.full((3, 6), 100.0).tolist()}
    other = {"key": "N=4", "control_points": 4, "success": True, "energy_j": 2.2,
             "control_points_rad_s": np.full((3, 4), 110.0).tolist()}
    summary = S.refinement_summary([other, datum])
    assert other["relative_error"] == pytest.approx(0.1, rel=1e-12)
    assert other["energy_rel_diff"] == pytest.approx(0.1, rel=1e-12)
    assert summary["monotone"] is True


def test_disk_loading_sensitivity_fit_by_hand():
    """η ∝ A^0.1 exactly → +0.958 % per 10 % area (1.1^0.1 − 1)."""
    records = []
    for d in (2.8, 3.2, 3.6):
        area = np.pi * (d / 2) ** 2
        records.append({"rotor": "cruise", "diameter_m": d, "success": True, "efficiency": 0.2 * area**0.1})
    fit = S.disk_loading_summary(records)["sensitivity_pct_eta_per_10pct_area"]["cruise"]
    assert fit == pytest.approx(100 * (1.1**0.1 - 1), rel=1e-9)
    assert len(S.disk_loading_tasks()) == len(S.DIAMETERS["cruise"]) + len(S.DIAMETERS["lift"]) == 14 + 16


def test_every_point_is_on_file_as_soon_as_it_finishes(tmp_path):
    """Serial sweep of two points: when the progress line of the first is printed, the JSON
    already holds that point (and is not marked complete); an interrupted sweep loses at most
    the point in flight."""
    out = tmp_path / "s.json"
    seen = []

    class Progress:
        def write(self, text):
            if text.strip():
                saved = json.loads(out.read_text())
                seen.append((len(saved["results"]), saved["complete"]))

        def flush(self):
            pass

    run_sweep(S.refinement_tasks([4, 6], intervals=20), point_fn=S.solve_point, out_path=out, workers=1, study="refinement",
                progress=Progress(), summary_fn=S.refinement_summary)
    assert seen == [(1, False), (2, True)]
    saved = json.loads(out.read_text())
    assert saved["results"][1]["warm_started"] and not saved["results"][0]["warm_started"]


def test_warm_start_across_control_points_keeps_the_trajectory():
    """From N = 4 to N = 7 knots (a superset of the 4: the coarse natural spline is one of the
    fine ones) the fitted knots reproduce the rotor speeds at every evaluation point; T, the
    states and Ω are carried over unchanged."""
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.ocp.splines import natural_spline_matrix
    from evtol_planner.request import PlanRequest, resolve_request
    ac = load_aircraft(None)
    coarse = TransitionProblem(ac, 4, "collocation", 10)
    fine = TransitionProblem(ac, 7, "collocation", 10)
    z4 = coarse.initial_guess(resolve_request(PlanRequest(num_control_points=4, intervals=10), ac))
    c4 = z4[:12].reshape(4, 3)
    S4, S7 = (natural_spline_matrix(n, coarse.fractions) for n in (4, 7))
    z7 = fine.warm_start_from(4, z4)
    assert z7.size == fine.layout.size and fine.constraints.size == coarse.constraints.size
    assert np.allclose(S7 @ z7[:21].reshape(7, 3), S4 @ c4, atol=1e-12)
    assert np.array_equal(z7[21:], z4[12:])
    assert np.array_equal(fine.warm_start_from(7, z7), z7)        # the same N: unchanged


def test_continuation_chains_start_next_to_the_seed():
    """Refinement: from N = 8 down one chain and up two interleaved ones; disk loading: from the
    aircraft's own diameters (lift 3.2 m, cruise 2.85 m) outwards, one 0.125 m step at a time,
    every task in exactly one chain."""
    tasks = S.refinement_tasks(range(4, 25, 2))
    chains = S.refinement_chains([t for t in tasks if t["control_points"] != 8], 8)
    assert [[t["control_points"] for t in c] for c in chains] == [[6, 4], [10, 14, 18, 22], [12, 16, 20, 24]]
    tasks = S.disk_loading_tasks()
    chains = S.disk_loading_chains(tasks, {"cruise": 2.85, "lift": 3.2})
    d = [[t["diameter_m"] for t in c] for c in chains]
    assert [c[0] for c in d] == [2.75, 2.875, 3.125, 3.25]
    assert all(np.allclose(np.abs(np.diff(c)), 0.125) for c in d if len(c) > 1)
    assert sorted(t["key"] for c in chains for t in c) == sorted(t["key"] for t in tasks)



def test_refinement_power_error_is_the_stated_relative_l2_norm():
    """By hand, the power metric: constant power profiles p and 1.2 p (on different time
    grids) differ by 0.2; a record without power profiles has none."""
    datum = {"key": "N=6", "control_points": 6, "success": True, "energy_j": 2.0,
             "control_points_rad_s": np.full((3, 6), 100.0).tolist(),
             "time_fraction": [0.0, 0.5, 1.0], "power_w": [[5e4] * 3, [5e4] * 3, [4e5] * 3]}
    other = {"key": "N=4", "control_points": 4, "success": True, "energy_j": 2.2,
             "control_points_rad_s": np.full((3, 4), 110.0).tolist(),
             "time_fraction": [0.0, 0.25, 0.75, 1.0], "power_w": [[6e4] * 4, [6e4] * 4, [4.8e5] * 4]}
    summary = S.refinement_summary([other, datum])
    assert other["power_relative_error"] == pytest.approx(0.2, rel=1e-12)
    assert summary["power_monotone"] is True and summary["power_errors"]["N=4"] == pytest.approx(0.2)
    bare = {k: v for k, v in other.items() if k not in ("time_fraction", "power_w", "power_relative_error")}
    assert S.refinement_summary([bare, datum])["power_monotone"] is None


def test_a_warm_started_point_keeps_the_lower_objective_of_its_two_starts(default_aircraft, monkeypatch):
    """solve_point solves a warm-started point from its neighbour and from the initial guess
    and keeps the lower successful objective E + R, listing both (stub problem: energies chosen
    so that each start wins once; a failed start never wins; a lower E with a larger R loses)."""
    from types import SimpleNamespace

    def solution(energy, success=True, regularization_j=0.0):
        return SimpleNamespace(success=success, status="Solve_Succeeded" if success else "Infeasible_Problem_Detected",
                               energy_j=energy, duration_s=10.0, iterations=5, attempts=[],
                               request=SimpleNamespace(mass_kg=default_aircraft.mass_kg, num_control_points=4),
                               states=np.array([[0.1, 0, 0, 0, 0, 100.0], [45.0, 0, 0, 0, 300.0, 100.0]]),
                               control_points_rad_s=np.zeros((3, 4)), time_s=np.array([0.0, 10.0]),
                               power_w=np.zeros((2, 3)), z=np.array([energy]),
                               regularization_j=regularization_j)

    class StubProblem:
        def __init__(self, energies):
            self.energies = energies

        def warm_start_from(self, n, z):
            return z

        def solve(self, req, initial_z=None, should_stop=None):
            return self.energies["neighbour" if initial_z is not None else "initial guess"]

    task = {"key": "N=4", "control_points": 4}
    warm = {"control_points": 4, "z": np.array([1.0])}
    for energies, expected in (({"neighbour": solution(3.0), "initial guess": solution(2.0)}, "initial guess"),
                               ({"neighbour": solution(2.0), "initial guess": solution(3.0)}, "neighbour"),
                               ({"neighbour": solution(3.0), "initial guess": solution(1.0, success=False)}, "neighbour")):
        stub = SimpleNamespace(aircraft=default_aircraft, get=lambda req, e=energies: StubProblem(e))
        monkeypatch.setitem(S._CACHES, "", stub)
        record, next_warm = S.solve_point(task, warm)
        assert record["start"] == expected and record["success"]
        assert [s["start"] for s in record["starts"]] == ["neighbour", "initial guess"]
        assert record["energy_j"] == min(s.energy_j for s in energies.values() if s.success)
        assert next_warm["z"][0] == record["energy_j"]
    smoother = {"neighbour": solution(2.0, regularization_j=1.5), "initial guess": solution(3.0)}
    monkeypatch.setitem(S._CACHES, "", SimpleNamespace(aircraft=default_aircraft, get=lambda req: StubProblem(smoother)))
    record, _ = S.solve_point(task, warm)
    assert record["start"] == "initial guess" and record["energy_j"] == 3.0
    # the seed (no neighbour) has a single start; so has a point whose warm start failed and
    # was retried from the initial guess inside the solve
    record, _ = S.solve_point(task, None)
    assert [s["start"] for s in record["starts"]] == ["initial guess"]
    retried = solution(2.5)
    retried.attempts = ["warm start: Maximum_Iterations_Exceeded", "initial guess: Solve_Succeeded"]
    stub = SimpleNamespace(aircraft=default_aircraft,
                           get=lambda req: StubProblem({"neighbour": retried, "initial guess": solution(1.0)}))
    monkeypatch.setitem(S._CACHES, "", stub)
    record, _ = S.solve_point(task, warm)
    assert [s["start"] for s in record["starts"]] == ["neighbour"] and record["energy_j"] == 2.5


def test_resume_from_a_partial_file_solves_only_the_missing_points(tmp_path):
    """A sweep interrupted after its first point (the file holds one record, not complete):
    --resume keeps that record as it is and solves the rest; E(N) then decreases with N."""
    out = tmp_path / "partial.json"
    tasks = S.refinement_tasks([4, 6, 8], intervals=20)
    first = run_sweep(tasks, point_fn=S.solve_point, out_path=out, workers=1, study="refinement", summary_fn=S.refinement_summary)
    saved = json.loads(out.read_text())
    kept = saved["results"][0]
    saved["results"], saved["complete"] = [kept], False
    out.write_text(json.dumps(saved))
    again = run_sweep(tasks, point_fn=S.solve_point, out_path=out, workers=1, resume=True, study="refinement",
                        summary_fn=S.refinement_summary)
    by_key = {r["key"]: r for r in again}
    assert by_key[kept["key"]]["wall_s"] == kept["wall_s"]                     # not solved again
    assert sorted(by_key) == sorted(r["key"] for r in first)
    assert all(r["success"] for r in again)
    energies = [by_key[f"N={n}"]["energy_j"] for n in (4, 6, 8)]
    assert energies[0] > energies[1] > energies[2]                             # monotone E(N)
    assert json.loads(out.read_text())["summary"]["energy_monotone"] is True


def test_point_time_limit_records_a_failure_and_the_sweep_goes_on(tmp_path):
    """A point whose solves exceed --point-time-limit is recorded as failed, naming the limit;
    the next point is still solved."""
    tasks = [dict(t, time_limit_s=1e-3) if t["control_points"] == 4 else t
             for t in S.refinement_tasks([4, 6], intervals=20)]
    records = run_sweep(tasks, point_fn=S.solve_point, out_path=tmp_path / "limited.json", workers=1, study="refinement",
                          summary_fn=S.refinement_summary)
    by_n = {r["control_points"]: r for r in records}
    assert not by_n[4]["success"] and "time limit" in by_n[4]["status"]
    assert by_n[6]["success"]


def test_a_warm_start_over_its_iteration_cap_is_solved_cold(paper_aircraft, monkeypatch):
    """The fallback policy (ocp/ipopt.py): a warm start that hits WARM's iteration cap (here 3)
    is followed by the cold solve from the initial guess, and both attempts are listed."""
    from evtol_planner.ocp import ipopt
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.request import PlanRequest, resolve_request
    monkeypatch.setitem(ipopt.OPTION_SETS, "warm", dict(ipopt.WARM, max_iter=3))
    problem = TransitionProblem(paper_aircraft, 6, "collocation", 20)
    req = resolve_request(PlanRequest(num_control_points=6, intervals=20), paper_aircraft)
    far = resolve_request(PlanRequest(num_control_points=6, intervals=20, final_speed_m_s=30.0), paper_aircraft)
    start = problem.solve(far)
    sol = problem.solve(req, initial_z=start.z)
    assert sol.attempts == ["warm start: Maximum_Iterations_Exceeded", "initial guess: Solve_Succeeded"]
    assert sol.success and sol.iterations > 3
