"""The nominal plan on edgewise rotor maps (model/rotor_map_2d.py), against the axial one.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/edgewise_plan.py [--config CONFIG.yaml] [--out STEM]

In one process: the aircraft (default: the shipped default config) planned with its axial maps (the baseline) and with
``rotor_flow: edgewise`` (2-D maps over ψ and χ, the H-forces in eqs 1–2), each solved three
times cold after its build (the figure is the median; the ratio is edgewise / axial). Then the
edgewise optimum re-simulated through the full azimuthal BEM (edgewise.py, DOP853 rtol 1e-8),
and the energy, final speed and altitude against the plan; the issue's bar is 0.5 % in
energy and final speed. Before it, the maps against the azimuthal BEM at the plan's points:
each rotor group's largest thrust difference and the thrust impulse ∫(T_BEM − T_map) dt (the
plan is flown open loop, so a map error in the lift rotors' thrust difference becomes a pitching
moment the pitch dynamics integrate twice). Writes ``OUT.txt`` and ``OUT.json``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _plan(aircraft, label, lines):
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.request import PlanRequest, resolve_request

    t0 = time.perf_counter()
    cache = ProblemCache(aircraft)
    cache.get(resolve_request(PlanRequest(), aircraft))
    build_s = time.perf_counter() - t0
    times, sol = [], None
    for _ in range(3):
        t0 = time.perf_counter()
        sol = cache.solve(PlanRequest(), warm_start=False)
        times.append(time.perf_counter() - t0)
    plan = plan_from_solution(sol, aircraft)
    lines.append(f"{label}: E = {plan.energy_j / 1e6:.4f} MJ shaft, "
                 f"{(plan.electrical_energy_j or plan.energy_j) / 1e6:.4f} MJ battery, "
                 f"T = {plan.duration_s:.3f} s, eta = {100 * plan.efficiency:.2f} %, "
                 f"x_f = {plan.states['x_m'][-1]:.1f} m, {sol.iterations} iterations, "
                 f"solve {statistics.median(times):.3f} s (median of {[round(t, 3) for t in times]}), "
                 f"build {build_s:.1f} s (maps from the cache or tabulated)")
    return plan, statistics.median(times)


def map_against_bem(plan, aircraft):
    """Per rotor group: (largest |T_BEM − T_map| in N, ∫(T_BEM − T_map) dt in N·s) over the
    plan's points, each BEM solved fresh (continued from the axial solution, as the table)."""
    import numpy as np

    from evtol_planner.model.atmosphere import density_kg_m3
    from evtol_planner.model.dynamics import ROTOR_GROUPS, rotor_axial_speeds_m_s, rotor_edgewise_speeds_m_s
    from evtol_planner.model.edgewise import edgewise_rotor_loads
    from evtol_planner.model.rotor_map import advance_angle_rad
    from evtol_planner.model.rotor_map_2d import (edgewise_angle_rad, edgewise_reference_speed_squared_m2_s2,
                                                  edgewise_rotor_map)

    t = np.asarray(plan.time_s)
    u, w = (np.asarray(plan.states[n]) for n in ("u_m_s", "w_m_s"))
    rho = density_kg_m3(np.asarray(plan.states["h_m"]))
    out = {}
    for group, vx, ve in zip(ROTOR_GROUPS, rotor_axial_speeds_m_s(u, w), rotor_edgewise_speeds_m_s(u, w)):
        rotor = aircraft.cruise_rotor if group == "cruise" else aircraft.lift_rotor
        r = rotor.radius_m
        omega = np.asarray(plan.rotor_speed_rad_s[group])
        c_t = edgewise_rotor_map(rotor).coefficients(advance_angle_rad(omega, vx, r),
                                                     edgewise_angle_rad(omega, vx, ve, r))[0]
        mapped = rho * edgewise_reference_speed_squared_m2_s2(omega, vx, ve, r) * np.pi * r**2 * c_t
        diff = edgewise_rotor_loads(rotor, omega, vx, ve, rho).thrust_n - mapped
        out[group] = {"max_abs_n": float(np.abs(diff).max()),
                      "impulse_n_s": float(np.sum(0.5 * (diff[1:] + diff[:-1]) * np.diff(t)))}
    return out


def main():
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.resimulate import compare, resimulate, schedule_from_plan

    ap = argparse.ArgumentParser()
    ap.add_argument("--config", help="aircraft config (default: the shipped default)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    axial = load_aircraft(args.config)
    edgewise = dataclasses.replace(axial, rotor_flow="edgewise")
    lines = [f"aircraft: {axial.name}"]
    axial_plan, axial_s = _plan(axial, "axial maps (baseline)", lines)
    edge_plan, edge_s = _plan(edgewise, "edgewise maps", lines)
    lines.append(f"solve time edgewise / axial = {edge_s / axial_s:.2f}")
    for key, unit, scale in (("energy_j", "MJ", 1e-6), ("electrical_energy_j", "MJ", 1e-6), ("duration_s", "s", 1.0),
                             ("efficiency", "%", 100.0)):
        a, e = axial_plan[key], edge_plan[key]
        if a is None:
            continue          # no powertrain: shaft energy only
        lines.append(f"  {key}: {a * scale:.4f} -> {e * scale:.4f} {unit} ({100 * (e / a - 1):+.2f} %)")
    against = map_against_bem(edge_plan, edgewise)
    for group, v in against.items():
        lines.append(f"map against the azimuthal BEM along the plan, {group}: largest |T_BEM - T_map| "
                     f"{v['max_abs_n']:.2f} N, thrust impulse {v['impulse_n_s']:+.2f} N s")
    t0 = time.perf_counter()
    x0 = [edge_plan.states[n][0] for n in ("u_m_s", "w_m_s", "theta_rad", "q_rad_s", "x_m", "h_m")]
    resim = resimulate(edgewise, schedule_from_plan(edge_plan, edgewise), float(edge_plan.duration_s), x0)
    cmp = compare(edge_plan, resim, edgewise)
    lines.append(f"re-simulated through the azimuthal BEM in {time.perf_counter() - t0:.0f} s: "
                 f"E = {resim['energy_j'] / 1e6:.4f} MJ ({100 * cmp['energy_rel_diff']:+.3f} %), "
                 f"final speed {resim['final_speed_m_s']:.3f} m/s ({100 * cmp['final_speed_rel_diff']:+.3f} %), "
                 f"final altitude {cmp['final_altitude_diff_m']:+.3f} m (bar: 0.5 % in energy and final speed)")
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.with_suffix(".txt").write_text(text + "\n")
        summary = {"axial": {k: axial_plan[k] for k in ("energy_j", "electrical_energy_j", "duration_s", "efficiency")},
                   "edgewise": {k: edge_plan[k] for k in ("energy_j", "electrical_energy_j", "duration_s", "efficiency")},
                   "solve_s": {"axial": axial_s, "edgewise": edge_s},
                   "iterations": {"axial": axial_plan.solver["iterations"],
                                  "edgewise": edge_plan.solver["iterations"]},
                   "map_against_bem": against,
                   "resimulation": {k: cmp[k] for k in ("energy_rel_diff", "final_speed_rel_diff", "final_altitude_diff_m")}}
        args.out.with_suffix(".json").write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
