"""Open loop beside closed loop under the closed-loop issue's five scenarios, in fast mode
(evtol_planner/closed_loop/flight.py: the ROS run's simulator, disturbances and guidance policy, stepped
directly).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/closed_loop.py [--out STEM]   (default benchmarks/results/closed_loop/DATE)

A scenario's ``rotor_flow`` is the simulator's alone: the planner keeps the config's axial
maps, the sim flies the azimuthal BEM with its dynamic inflow (evtol_planner/sim/edgewise_kernel.py).

Targets (2-core machine): closed loop keeps the maximum altitude deviation ≤ 2 m and ends
within 1 m/s of the final-speed target in every scenario; re-plan latency p95 ≤ 150 ms. The
latency is the re-plan's solve time here (the ROS run adds its transport and the contention
with the sim). Each disturbance's energy is given against still air in the same mode.
Writes OUT.txt (the table) and OUT.json (every figure).
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_path import run_stem  # noqa: E402

SCENARIOS = {
    "still air": {},
    "headwind 5 m/s": {"wind_x_m_s": -5.0},
    "vertical 1-cosine gust 5 m/s at 5 s (2 s)": {"gust_m_s": 5.0, "gust_start_s": 5.0, "gust_length_s": 2.0},
    "moderate turbulence (seed 1)": {"turbulence": "moderate", "seed": 1},
    "mass +5 %": {"mass_factor": 1.05},
    # model error from physics the planner leaves out: its maps are axial, the sim's rotors
    # see the edgewise stream (the azimuthal BEM with the dynamic inflow)
    "rotors in edgewise flow (sim only)": {"rotor_flow": "edgewise"},
}


def main():
    from evtol_planner.config import load_aircraft
    from evtol_planner.closed_loop.flight import PHYSICS_RATE_HZ, REPLAN_LATENCY_S, fly
    from evtol_planner.closed_loop.guidance import REPLAN_INTERVALS, GuidanceConfig
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest, resolve_request
    from evtol_planner.sim.disturbances import Disturbance
    from evtol_planner.sim.simulator import Simulator

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    ac = load_aircraft()
    cache = ProblemCache(ac)
    req = resolve_request(PlanRequest(), ac)
    sol = cache.solve(req)
    rows, results = [], {}
    for name, fields in SCENARIOS.items():
        for mode in ("open_loop", "closed_loop"):
            t0 = time.perf_counter()
            world = dict(fields)
            flow = world.pop("rotor_flow", None)
            sim = None if flow is None else Simulator(dataclasses.replace(ac, rotor_flow=flow), 1.0 / PHYSICS_RATE_HZ,
                                                      req.altitude_m)
            flight = fly(cache, req, sol, Disturbance(**world), GuidanceConfig(mode=mode), simulator=sim)
            s = flight.summary(req.final_speed_m_s)
            s["wall_s"] = time.perf_counter() - t0
            results.setdefault(name, {})[mode] = s
            print(f"{name:42s} {mode:11s} Δh_max {s['max_altitude_deviation_m']:6.2f} m  "
                  f"V_f {s['final_speed_m_s']:6.2f} m/s  E {s['energy_j'] / 1e6:7.3f} MJ  "
                  f"re-plans {s['replans']:3d} ({s['failed_replans']} failed)  {s['wall_s']:.1f} s", flush=True)
    still = results["still air"]
    lines = [f"# closed loop vs open loop, fast mode, {dt.datetime.now().isoformat(timespec='seconds')}, "
             f"{platform.node()} ({os.cpu_count()} cores), nominal plan {sol.energy_j / 1e6:.3f} MJ / "
             f"{sol.duration_s:.2f} s; re-plans at 5 Hz on {REPLAN_INTERVALS} intervals, in force "
             f"{REPLAN_LATENCY_S} s after their state",
             "| scenario | mode | max altitude deviation [m] | final speed [m/s] | energy [MJ] | vs still air | "
             "re-plans (failed) | latency p50 / p95 / max [s] | inside bounds |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, modes in results.items():
        for mode, s in modes.items():
            lat = s["replan_latency_s"]
            latency = "–" if lat["p50"] is None else f"{lat['p50']:.3f} / {lat['p95']:.3f} / {lat['max']:.3f}"
            cost = (s["energy_j"] / still[mode]["energy_j"] - 1) * 100
            lines.append(f"| {name} | {mode.replace('_', ' ')} | {s['max_altitude_deviation_m']:.2f} | "
                         f"{s['final_speed_m_s']:.2f} | {s['energy_j'] / 1e6:.3f} | {cost:+.1f} % | "
                         f"{s['replans']} ({s['failed_replans']}) | {latency} | {'yes' if s['success'] else 'no'} |")
    closed = [m["closed_loop"] for m in results.values()]
    lat95 = max(c["replan_latency_s"]["p95"] for c in closed)
    lines.append("")
    lines.append(f"closed loop inside ±2 m and 1 m/s in every scenario: {all(c['success'] for c in closed)}; "
                 f"worst re-plan latency p95 {lat95:.3f} s (target 0.150 s: "
                 f"{'met' if lat95 <= 0.150 else 'not met'})")
    text = "\n".join(lines)
    print(text)
    out = args.out or str(run_stem("closed_loop"))
    Path(out + ".txt").write_text(text + "\n")
    Path(out + ".json").write_text(json.dumps(results, indent=1, default=str))


if __name__ == "__main__":
    main()
