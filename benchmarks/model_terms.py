"""The default aircraft's nominal plan, one model term at a time: what each change of the
model does to E, T, η and x_f.

    .venv/bin/python benchmarks/model_terms.py [--out benchmarks/results/model_terms/DATE.md]

Each row adds one term to the one above:
  1. uniform stations, trapezoid in r, C_Lα = 2π, shaft energy (the paper's terms);
  2. + cosine stations and the cosine rule (bem.py);
  3. + Helmbold's finite-wing lift slope (5.26 /rad at AR 11.2);
  4. + the powertrain: the plan minimizes battery energy (powertrain.py): the shipped default
     config, lift_plus_cruise.yaml;
  5. + rotors in edgewise flow (rotor_map_2d.py): lift_plus_cruise_edgewise.yaml. Its maps
     tabulate ~5 min per rotor on two cores on a machine's first use.
Every row reports both energies: the battery's of rows 1–3 is their plan flown through the
default powertrain (the plan's own shaft powers, trapezoid over its points).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def variants():
    from evtol_planner.config import CONFIG_DIR, load_aircraft
    from evtol_planner.model.bem import Rotor

    shipped = load_aircraft()
    edgewise = load_aircraft(CONFIG_DIR / "lift_plus_cruise_edgewise.yaml")

    def uniform(rotor: Rotor) -> Rotor:
        return rotor.with_stations(np.linspace(rotor.hub_radius_m, rotor.radius_m, len(rotor.r_m)), "trapezoid")

    helmbold = dataclasses.replace(shipped, powertrain=None)
    quadrature = dataclasses.replace(helmbold, wing=dataclasses.replace(shipped.wing, lift_slope_per_rad=2 * np.pi))
    paper_terms = dataclasses.replace(quadrature, lift_rotor=uniform(shipped.lift_rotor),
                                      cruise_rotor=uniform(shipped.cruise_rotor))
    return shipped, [("uniform stations, trapezoid in r, C_Lα 2π, shaft energy", paper_terms),
                     ("+ cosine stations and rule", quadrature),
                     (f"+ Helmbold C_Lα {shipped.wing.lift_slope_per_rad:.2f} /rad", helmbold),
                     ("+ powertrain, battery energy minimized: the default config", shipped),
                     ("+ rotors in edgewise flow: lift_plus_cruise_edgewise.yaml", edgewise)]


def battery_energy_j(plan, powertrain_aircraft):
    from evtol_planner.model.dynamics import electrical_power_w
    n = powertrain_aircraft.lift_rotors_per_group
    p = plan.power_w
    shaft = n * (np.array(p["lift_front"]) + np.array(p["lift_rear"])) + np.array(p["cruise"])
    return float(np.trapezoid(electrical_power_w(powertrain_aircraft, shaft), plan.time_s))


def main():
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.request import PlanRequest

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    shipped, rows = variants()
    lines = ["| model | E shaft [MJ] | E battery [MJ] | T [s] | η shaft [%] | x_f [m] | IPOPT it | solve [s] |",
             "|---|---|---|---|---|---|---|---|"]
    previous = None
    for name, ac in rows:
        t0 = time.perf_counter()
        sol = ProblemCache(ac).solve(PlanRequest())
        wall = time.perf_counter() - t0
        plan = plan_from_solution(sol, ac)
        battery = plan.electrical_energy_j or battery_energy_j(plan, shipped)
        x_f = plan.states["x_m"][-1]
        row = (plan.energy_j, battery, plan.duration_s, plan.efficiency, x_f)
        delta = "" if previous is None else (
            f" (ΔE {100 * (row[0] / previous[0] - 1):+.2f} %, ΔE_batt {100 * (row[1] / previous[1] - 1):+.2f} %, "
            f"ΔT {row[2] - previous[2]:+.2f} s, Δη {100 * (row[3] - previous[3]):+.2f} pt, Δx_f {row[4] - previous[4]:+.0f} m)")
        print(f"{name}: {sol.status}, E {row[0] / 1e6:.3f} MJ, battery {row[1] / 1e6:.3f} MJ, T {row[2]:.2f} s, "
              f"η {100 * row[3]:.2f} %, x_f {x_f:.0f} m, {sol.iterations} it{delta}", flush=True)
        lines.append(f"| {name} | {row[0] / 1e6:.3f} | {row[1] / 1e6:.3f} | {row[2]:.2f} | {100 * row[3]:.2f} | "
                     f"{x_f:.0f} | {sol.iterations} | {wall:.2f} |")
        previous = row
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        from evtol_planner.io import atomic_write_text
        atomic_write_text(args.out, text)


if __name__ == "__main__":
    main()
