"""Simulator throughput with the rotors resolved over azimuth (``rotor_flow: edgewise``).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sim_edgewise.py [--seconds 19.3] [--inflow both] [--out FILE]

Flies the default plan's transition controls (benchmarks/data/plan_default_collocation.json, a frozen default plan)
at 200 Hz, one ``step`` per setpoint, with the compiled edgewise step
(evtol_planner/sim/edgewise_kernel.py) for each annulus inflow (``--inflow``: dynamic, quasi_steady or
both), and the first 0.3 s of them with the numeric model (the baseline, same process).
Prints the wall time per step (median, p99, max), the real-time factor (simulated seconds per
wall second; ≥ 1 is what the sim node needs at 200 Hz), the kernel retries, the steps
re-seeded from the numeric inflow, the numeric steps, and the final state; with both inflows,
what the dynamic inflow's lag changes in the final state and energy. The first run on a
machine also compiles the kernels (~15 s each), not timed here.
"""
import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from evtol_planner.config import load_aircraft  # noqa: E402
from evtol_planner.plan import read_plan  # noqa: E402
from evtol_planner.ocp.resimulate import schedule_from_plan  # noqa: E402
from evtol_planner.sim.edgewise_kernel import EDGEWISE_INFLOWS  # noqa: E402
from evtol_planner.sim.simulator import Simulator  # noqa: E402

PLAN = ROOT / "benchmarks" / "data" / "plan_default_collocation.json"
RATE_HZ = 200.0


def fly(sim, speeds, numeric_at=None):
    """Wall time per step; ``numeric_at`` collects the plan times of the numeric steps."""
    costs = np.empty(len(speeds))
    for i, s in enumerate(speeds):
        before = sim.fallback_steps
        t0 = time.perf_counter()
        sim.set_rotor_speeds(s)
        sim.step()
        costs[i] = time.perf_counter() - t0
        if numeric_at is not None and sim.fallback_steps > before:
            numeric_at.append(i / RATE_HZ)
    return costs


def line(name, costs, sim):
    rate = len(costs) / RATE_HZ / costs.sum()
    stepper = sim._edgewise_steps
    counts = "" if stepper is None else (f", {stepper.retried_steps} kernel retries, {sim.reseeded_steps} re-seeded, "
                                         f"{sim.fallback_steps} numeric steps")
    counts += f" ({sim.unconverged_steps} of the numeric steps with an annulus unsolved)"
    return (f"{name}: {len(costs)} steps, per step median {np.median(costs) * 1e3:.2f} ms, p99 "
            f"{np.percentile(costs, 99) * 1e3:.2f} ms, max {costs.max() * 1e3:.1f} ms, {rate:.2f}x real time{counts}"), rate


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=None, help="simulated seconds (default: the whole plan)")
    parser.add_argument("--inflow", choices=[*EDGEWISE_INFLOWS, "both"], default="both",
                        help="the compiled step's annulus inflow (default: both)")
    parser.add_argument("--out", type=Path, default=None, help="also write the report to this file")
    args = parser.parse_args(argv)
    plan = read_plan(PLAN)
    duration = float(plan.duration_s) if args.seconds is None else min(args.seconds, float(plan.duration_s))
    speeds = schedule_from_plan(plan)(np.arange(0.0, duration, 1.0 / RATE_HZ))
    aircraft = replace(load_aircraft(), rotor_flow="edgewise")
    lines = [f"aircraft: {aircraft.name}, rotor_flow edgewise, {RATE_HZ:.0f} Hz, the default plan's controls"]
    rates, finals = {}, {}
    for inflow in EDGEWISE_INFLOWS if args.inflow == "both" else (args.inflow,):
        compiled = Simulator(aircraft, step_s=1.0 / RATE_HZ, edgewise_inflow=inflow)
        fly(compiled, speeds[:2])                      # warm: buffers, first seed
        compiled.reset()
        numeric_at = []
        costs = fly(compiled, speeds, numeric_at)
        text, rates[inflow] = line(f"compiled, {inflow} inflow", costs, compiled)
        state = compiled.sim.state
        finals[inflow] = (state.copy(), compiled.sim.energy_j)
        lines.append(text + f"; final u {state[0]:.4f} m/s, h {state[5]:.4f} m, E {compiled.sim.energy_j / 1e6:.4f} MJ")
        fast = costs[costs < 0.05]
        lines.append(f"  the {len(fast)} steps under 50 ms: median {np.median(fast) * 1e3:.2f} ms, "
                     f"{len(fast) / RATE_HZ / fast.sum():.2f}x real time; the {len(costs) - len(fast)} others "
                     f"{(costs.sum() - fast.sum()):.1f} s in all")
        lines.append("  numeric steps at plan time [s]: " + (", ".join(f"{t:.3f}" for t in numeric_at) or "none"))
    if len(finals) == 2:
        (x_d, e_d), (x_q, e_q) = finals["dynamic"], finals["quasi_steady"]
        lines.append(f"dynamic - quasi-steady inflow at the end: u {x_d[0] - x_q[0]:+.4f} m/s "
                     f"({100 * (x_d[0] / x_q[0] - 1):+.3f} %), h {x_d[5] - x_q[5]:+.4f} m, "
                     f"E {100 * (e_d / e_q - 1):+.4f} %; real time dynamic / quasi-steady = "
                     f"{rates['dynamic'] / rates['quasi_steady']:.1f}x")
    numeric = Simulator(aircraft, step_s=1.0 / RATE_HZ, compiled=False)
    text, base = line("numeric (baseline)", fly(numeric, speeds[:60]), numeric)
    lines.append(text)
    for inflow, rate in rates.items():
        lines.append(f"compiled {inflow} / numeric = {rate / base:.1f}x")
    report = "\n".join(lines)
    print(report)
    if args.out:
        args.out.write_text(report + "\n")


if __name__ == "__main__":
    main()
