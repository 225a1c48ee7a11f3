"""IPOPT barrier strategies on the rotor-map NLP, over the requests the studies make.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/plan_options.py

Cold solves from the initial guess: the adaptive barrier with its default quality-function
oracle, with LOQO's rule (the product's choice for the map model), and the monotone
(Fiacco–McCormick) update; then warm re-solves from the nominal optimum to other final
speeds: primal-dual (IPOPT's warm-start options, adaptive or monotone barrier) and from the
primal point alone (the product's choice for the map model). Prints wall time, iterations, status and E of each, and the total
time of each strategy relative to the product's.
"""
from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

CASES = [{}, {"final_speed_m_s": 30}, {"final_speed_m_s": 60}, {"num_control_points": 4},
         {"num_control_points": 24}, {"lift_rotor_diameter_m": 2.625}, {"lift_rotor_diameter_m": 4.5},
         {"cruise_rotor_diameter_m": 2.625}, {"cruise_rotor_diameter_m": 4.25}, {"mass_kg": 3000},
         {"altitude_m": 1500}]
COLD = {"adaptive (quality function)": {"mu_strategy": "adaptive", "mu_oracle": "quality-function"},
        "adaptive (LOQO), the product's": {"mu_strategy": "adaptive", "mu_oracle": "loqo"},
        "monotone": {"mu_strategy": "monotone"}}


def solver_with(problem, label, extra):
    """The problem's solver with the product's cold options changed by ``extra``."""
    from evtol_planner.ocp.ipopt import COLD as PRODUCT
    return problem.solvers.with_options("bench_" + re.sub(r"\W+", "_", label), dict(PRODUCT, **extra))


def run(solver, **args):
    t0 = time.perf_counter()
    result = solver(**args)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    return wall, stats["iter_count"], stats["return_status"], float(result["f"]) * 1e7, result


def cell(wall, iterations, status, energy):
    return f"{wall:5.3f} s {iterations:4d} it {status[:14]:14s} E+R {energy / 1e6:7.3f} MJ"


def print_totals(columns, totals, product):
    print("  columns: " + " | ".join(columns))
    print("  total: " + ", ".join(f"{name} {t:.2f} s ({t / totals[product]:.2f}× the product's)"
                                  for name, t in totals.items()))


def main():
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.ipopt import WARM
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.request import PlanRequest, resolve_request

    ac = load_aircraft()
    problems, totals = {}, {name: 0.0 for name in COLD}
    print("cold solves (rotor model map, default aircraft, 60 Hermite–Simpson intervals):")
    for case in CASES:
        req = resolve_request(PlanRequest(**case), ac)
        key = (req.num_control_points, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
        problem = problems.get(key)
        if problem is None:      # a problem holds the rotor maps of one diameter pair
            problem = problems[key] = TransitionProblem(
                ac.with_changes(None, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m), req.num_control_points)
        lbz, ubz, lbg, ubg = problem.bounds(req)
        args = dict(x0=problem.initial_guess(req), p=problem.parameters(req), lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
        cells = []
        for name, extra in COLD.items():
            wall, it, status, energy, _ = run(solver_with(problem, name, extra), **args)
            totals[name] += wall
            cells.append(cell(wall, it, status, energy))
        print(f"  {json.dumps(case):34s} " + " | ".join(cells))
    print_totals(COLD, totals, "adaptive (LOQO), the product's")

    problem = problems[8]
    req = resolve_request(PlanRequest(), ac)
    lbz, ubz, lbg, ubg = problem.bounds(req)
    *_, solution = run(solver_with(problem, "adaptive (LOQO), the product's", COLD["adaptive (LOQO), the product's"]),
                       x0=problem.initial_guess(req), p=problem.parameters(req), lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
    primal_dual = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                   "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                   "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-5}
    warm = {"primal-dual, adaptive (LOQO)": (dict(primal_dual), True),
            "primal-dual, monotone": (dict(primal_dual, mu_strategy="monotone"), True),
            "primal only, the product's": ({"max_iter": WARM["max_iter"]}, False)}
    print("warm re-solves from the nominal (45 m/s) optimum, best of 3:")
    totals = {name: 0.0 for name in warm}
    for speed in (40.0, 46.0, 50.0):
        warm_req = resolve_request(PlanRequest(final_speed_m_s=speed), ac)
        lbz, ubz, lbg, ubg = problem.bounds(warm_req)
        cells = []
        for name, (extra, with_multipliers) in warm.items():
            solver = solver_with(problem, name, extra)
            args = dict(x0=np.clip(np.asarray(solution["x"]).ravel(), lbz, ubz), p=problem.parameters(warm_req), lbx=lbz, ubx=ubz,
                        lbg=lbg, ubg=ubg)
            if with_multipliers:
                args.update(lam_x0=solution["lam_x"], lam_g0=solution["lam_g"])
            wall, it, status, energy, _ = min((run(solver, **args) for _ in range(3)), key=lambda r: r[0])
            totals[name] += wall
            cells.append(cell(wall, it, status, energy))
        print(f"  V_f {speed:4.0f} m/s  " + " | ".join(cells))
    print_totals(warm, totals, "primal only, the product's")


if __name__ == "__main__":
    main()
