"""Closed-loop re-plans solved again offline: the cost of one IPOPT iteration and the latency
of a re-plan, on the same starts, without the flight around them.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/replan_corpus.py [--every 2] [--rounds 2]

Flies the closed loop in fast mode under the vertical 1-cosine gust (5 m/s at 5 s), capturing
every re-plan's arguments (the request from the flown state, the plan in force, the elapsed
time, the multipliers); then solves every ``--every``-th of them again, ``--rounds`` times,
and prints ms per IPOPT iteration, converged count and latency p50 / p95. The baseline in the
same process is the nominal plan's cold solve, timed between the rounds: this machine's speed
drifts by 20–30 % over minutes, and the ratio of the two is what compares across runs
(benchmarks/results/replan_corpus/2026-12-17.md).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def capture(cache, request, solution):
    """The arguments of every re-plan of the gust flight (guidance.solve_replan's)."""
    import evtol_planner.closed_loop.guidance as guidance
    from evtol_planner.closed_loop.flight import fly
    from evtol_planner.sim.disturbances import Disturbance

    captured, solve = [], guidance.solve_replan

    def recording(cache_, req, previous, elapsed_s, multipliers=None, max_iterations=None, should_stop=None):
        captured.append((req, previous, elapsed_s, multipliers))
        return solve(cache_, req, previous, elapsed_s, multipliers, max_iterations, should_stop)
    guidance.solve_replan = recording
    try:
        fly(cache, request, solution, Disturbance(gust_m_s=5.0, gust_start_s=5.0, gust_length_s=2.0),
            guidance.GuidanceConfig(mode="closed_loop"))
    finally:
        guidance.solve_replan = solve
    return captured


def main():
    from evtol_planner.config import load_aircraft
    from evtol_planner.closed_loop.guidance import solve_replan
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest, resolve_request

    ap = argparse.ArgumentParser()
    ap.add_argument("--every", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    if args.every < 1 or args.rounds < 1:
        ap.error("--every and --rounds: integers ≥ 1")
    ac = load_aircraft()
    cache = ProblemCache(ac)
    nominal = resolve_request(PlanRequest(), ac)
    solution = cache.solve(nominal)
    corpus = capture(cache, nominal, solution)[::args.every]
    latencies, iterations, converged, baseline = [], 0, 0, []
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        cache.solve(nominal, warm_start=False)
        baseline.append(time.perf_counter() - t0)
        for item in corpus:
            t0 = time.perf_counter()
            sol = solve_replan(cache, *item)
            ok, its = bool(sol.success), sol.iterations
            latencies.append(time.perf_counter() - t0)
            iterations += its
            converged += ok
    lat = np.array(latencies)
    per_iteration = 1e3 * lat.sum() / max(iterations, 1)
    cold = float(np.median(baseline))
    print(f"{len(corpus)} re-plans of the gust flight × {args.rounds} rounds: {per_iteration:.2f} ms per IPOPT "
          f"iteration, {converged} of {lat.size} converged, latency p50 {1e3 * np.percentile(lat, 50):.0f} ms, "
          f"p95 {1e3 * np.percentile(lat, 95):.0f} ms")
    print(f"baseline, the same process: nominal cold solve {cold:.3f} s (median of {len(baseline)}); "
          f"re-plan p95 / nominal cold solve = {np.percentile(lat, 95) / cold:.3f}")


if __name__ == "__main__":
    main()
