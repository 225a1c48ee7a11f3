"""Simulator physics throughput (fast mode) and the CPU share that 200 Hz real time needs.

    .venv/bin/python benchmarks/sim.py [--seconds 5]

Targets (issue 5): ≥ 50× real time in fast mode at 200 Hz, < 25 % of a core at 200 Hz real
time. Latency percentiles need the ROS nodes and are not measured here yet.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evtol_planner.config import DEFAULT_CONFIG, PAPER_CODE_CONFIG, load_aircraft  # noqa: E402
from evtol_planner.model.aircraft import hover_trim  # noqa: E402
from sim_node.simulator import Simulator  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rate-hz", type=float, default=200.0)
    args = ap.parse_args()
    for (name, path), compiled in [(c, k) for c in (("default", DEFAULT_CONFIG), ("paper_code", PAPER_CODE_CONFIG))
                                   for k in (False, True)]:
        ac = load_aircraft(path)
        sim = Simulator(ac, step_s=1.0 / args.rate_hz, compiled=compiled)
        name = f"{name} ({'compiled' if compiled else 'numpy'})"
        omega, _, _ = hover_trim(ac)
        sim.set_rotor_speeds(np.array([omega, omega, 120.0]))
        sim.step()          # the first step after a reset is numeric (it seeds the BEM angles)
        costs = []
        t_end = time.perf_counter() + args.seconds
        while time.perf_counter() < t_end:
            t0 = time.perf_counter()
            sim.step()
            costs.append(time.perf_counter() - t0)
        costs = np.array(costs)
        steps_per_s = 1.0 / costs.mean()
        print(f"{name:22s}: RK4 step {1e3 * np.median(costs):.2f} ms median (p99 {1e3 * np.percentile(costs, 99):.2f} ms), "
              f"{steps_per_s:.0f} steps/s = {steps_per_s / args.rate_hz:.2f}× real time at {args.rate_hz:.0f} Hz "
              f"(target ≥ 50×); CPU at {args.rate_hz:.0f} Hz real time ≈ {100 * args.rate_hz / steps_per_s:.0f} % of a core "
              f"(target < 25 %); fallback steps {sim.fallback_steps}")


if __name__ == "__main__":
    main()
