"""Study sweeps: the same code path on a real Dask LocalCluster (loopback) and locally,
incremental JSON, resume, and the refinement metric."""
import json

import numpy as np
import pytest

from evtol_planner import studies as S


def test_refinement_sweep_on_a_local_dask_cluster_then_resume(tmp_path):
    import distributed      # a pinned dependency: a missing install must fail, not skip
    out = tmp_path / "refinement.json"
    tasks = S.refinement_tasks([4, 6], intervals=20)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        records = S.run_sweep(tasks, out_path=out, scheduler=cluster.scheduler_address,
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
    again = S.run_sweep(tasks, out_path=out, workers=1, resume=True, study="refinement")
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
