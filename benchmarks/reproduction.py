"""The paper's Table 4 and Fig 3/4, reproduced: both shipped configs × both transcriptions,
each optimum re-simulated with an adaptive integrator (DOP853, rtol 1e-8).

    .venv/bin/python benchmarks/reproduction.py [--out STEM]   (default benchmarks/results/reproduction/DATE)
        [--cases default:collocation,paper_code:paper,...]

A case is CONFIG:TRANSCRIPTION, CONFIG one of default, paper_code, paper_limits (the
paper-code aircraft with the power limits the paper's code effectively imposed,
benchmarks/data/configs/paper_code_effective_limits.yaml); the paper's march calls the rotor maps'
splines.

Writes OUT.json (every figure below), OUT.md (the table used in docs/reproduction.md) and
docs/figures/<config>_<transcription>.png (Fig 3/4 style, plan solid, re-simulation dashed).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_path import run_stem  # noqa: E402

PAPER = {"efficiency": 0.2467, "energy_j": 16.18e6, "duration_s": 13.49, "final_x_m": 356.0,
         "final_speed_m_s": 46.0, "max_theta_rad": 0.1}
ALL_CASES = ["default:collocation", "default:trapezoidal", "default:paper",
             "paper_code:collocation", "paper_code:paper", "paper_limits:collocation"]


def run_case(cfg: str, transcription: str, figures: Path, plans_stem: Path) -> dict:
    from evtol_planner.config import DEFAULT_CONFIG, PAPER_CODE_CONFIG, load_aircraft
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest
    from evtol_planner.ocp.resimulate import compare, resimulate, schedule_from_plan
    from evtol_planner.plan import write_plan
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.plots import plot_plan

    ac = load_aircraft({"default": DEFAULT_CONFIG, "paper_code": PAPER_CODE_CONFIG,
                        "paper_limits": ROOT / "benchmarks" / "data" / "configs" / "paper_code_effective_limits.yaml"}[cfg])
    t0 = time.perf_counter()
    sol = ProblemCache(ac).solve(PlanRequest(transcription=transcription))
    wall = time.perf_counter() - t0
    plan = plan_from_solution(sol, ac)
    t1 = time.perf_counter()
    x0 = np.array([plan.states[k][0] for k in plan.states])
    resim = resimulate(ac, schedule_from_plan(plan), plan.duration_s, x0)
    resim_wall = time.perf_counter() - t1
    cmp = compare(plan, resim, ac)
    name = f"{cfg}_{transcription}"
    figures.mkdir(parents=True, exist_ok=True)
    plot_plan(plan, ac, figures / f"{name}.png", overlay=resim)
    write_plan(plan, Path(f"{plans_stem}.plan_{name}.json"))
    st = plan.states
    row = {"case": name, "status": sol.status, "attempts": sol.attempts, "iterations": sol.iterations,
           "wall_s": wall, "energy_j": plan.energy_j, "duration_s": plan.duration_s,
           "efficiency": plan.efficiency, "final_x_m": st["x_m"][-1], "final_speed_m_s": plan.final_speed_m_s,
           "max_theta_rad": max(st["theta_rad"]), "peak_lift_power_w": max(max(plan.power_w["lift_front"]),
                                                                          max(plan.power_w["lift_rear"])),
           "peak_cruise_power_w": max(plan.power_w["cruise"]),
           "cruise_saturated_fraction": float(np.mean(np.array(plan.power_w["cruise"]) > 0.995 * ac.limits.cruise_power_max_w)),
           "lift_power_zero_time_s": _first_time_below(plan, 1e3),
           "regularization_j": sol.regularization_j,
           "resim": {"energy_rel_diff": cmp["energy_rel_diff"], "final_speed_rel_diff": cmp["final_speed_rel_diff"],
                     "final_altitude_diff_m": cmp["final_altitude_diff_m"], "violations": cmp["violations"],
                     "wall_s": resim_wall}}
    print(f"{name:24s} {sol.status} {sol.iterations} it {wall:6.1f} s: E {row['energy_j'] / 1e6:.3f} MJ, "
          f"T {row['duration_s']:.2f} s, η {100 * row['efficiency']:.2f} %, x_f {row['final_x_m']:.0f} m | resim "
          f"dE {100 * cmp['energy_rel_diff']:+.3f} %, dV {100 * cmp['final_speed_rel_diff']:+.3f} %, "
          f"dh {cmp['final_altitude_diff_m']:+.3f} m", flush=True)
    return row


def _first_time_below(plan, watts):
    t = np.array(plan.time_s)
    lift = np.maximum(np.array(plan.power_w["lift_front"]), np.array(plan.power_w["lift_rear"]))
    below = np.flatnonzero(lift < watts)
    return float(t[below[0]]) if below.size else None


def markdown(rows) -> str:
    head = ("| case | E [MJ] | T [s] | η [%] | x_f [m] | V_f [m/s] | max θ [rad] | peak P_lift [kW] | "
            "peak P_cruise [kW] | cruise at limit | IPOPT it | re-sim ΔE | re-sim ΔV_f | re-sim Δh_f [m] |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = [f"| paper Table 4 | {PAPER['energy_j'] / 1e6:.2f} | {PAPER['duration_s']:.2f} | "
             f"{100 * PAPER['efficiency']:.2f} | {PAPER['final_x_m']:.0f} | {PAPER['final_speed_m_s']:.0f} | 0.1 (bound) | "
             "< 103.7 | 468.3 | first half | – | – | – | – |"]
    for r in rows:
        rs = r["resim"]
        lines.append(f"| {r['case']} | {r['energy_j'] / 1e6:.3f} | {r['duration_s']:.2f} | {100 * r['efficiency']:.2f} | "
                     f"{r['final_x_m']:.0f} | {r['final_speed_m_s']:.2f} | {r['max_theta_rad']:.4f} | "
                     f"{r['peak_lift_power_w'] / 1e3:.1f} | {r['peak_cruise_power_w'] / 1e3:.1f} | "
                     f"{100 * r['cruise_saturated_fraction']:.0f} % of nodes | {r['iterations']} | "
                     f"{100 * rs['energy_rel_diff']:+.3f} % | {100 * rs['final_speed_rel_diff']:+.3f} % | "
                     f"{rs['final_altitude_diff_m']:+.2f} |")
    return head + "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--cases", default=",".join(ALL_CASES))
    args = ap.parse_args()
    rows = []
    out = Path(args.out) if args.out else run_stem("reproduction")
    out.parent.mkdir(parents=True, exist_ok=True)
    for case in args.cases.split(","):
        cfg, transcription = case.split(":")
        rows.append(run_case(cfg, transcription, ROOT / "docs" / "figures", out))
        # written after every case, so a stopped run keeps what it measured
        out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
        out.with_suffix(".md").write_text(markdown(rows))
    print(markdown(rows))


if __name__ == "__main__":
    main()
