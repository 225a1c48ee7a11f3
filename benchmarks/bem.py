"""BEM throughput on the numeric back end: one rotor, and the full 3-rotor dynamics RHS.

    .venv/bin/python benchmarks/bem.py [--seconds 3]

Prints evaluations per second for: one lift rotor (default aircraft, NeuralFoil table polar),
the same warm-started from the previous inflow angles (as the simulator does), and
evaluate_model (three rotors + wing + eqs 1–6), cold and warm.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evtol_planner.config import DEFAULT_CONFIG, PAPER_CODE_CONFIG, load_aircraft  # noqa: E402
from evtol_planner.model.aircraft import evaluate_model  # noqa: E402
from evtol_planner.model.bem import rotor_loads  # noqa: E402


def rate(fn, seconds):
    fn()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    return n / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    for name, path in (("default", DEFAULT_CONFIG), ("paper_code", PAPER_CODE_CONFIG)):
        ac = load_aircraft(path)
        rotor = ac.lift_rotor
        base = rate(lambda: rotor_loads(rotor, 100.0, 2.0, 1.2), args.seconds)
        phi = rotor_loads(rotor, 100.0, 2.0, 1.2).phi_rad
        warm = rate(lambda: rotor_loads(rotor, 100.0, 2.0, 1.2, phi_guess=phi), args.seconds)
        state = np.array([20.0, 0.5, 0.05, 0.0, 200.0, 100.0])
        speeds = np.array([90.0, 85.0, 150.0])
        rhs = rate(lambda: evaluate_model(ac, state, speeds), args.seconds)
        guess = evaluate_model(ac, state, speeds).phi_rad
        rhs_warm = rate(lambda: evaluate_model(ac, state, speeds, phi_guess=guess), args.seconds)
        print(f"{name:10s} ({rotor.num_evaluated} stations): one rotor {base:8.0f}/s cold, {warm:8.0f}/s warm "
              f"({warm / base:.2f}×); dynamics RHS (3 rotors) {rhs:7.0f}/s cold, {rhs_warm:7.0f}/s warm "
              f"({rhs_warm / rhs:.2f}×)")


if __name__ == "__main__":
    main()
