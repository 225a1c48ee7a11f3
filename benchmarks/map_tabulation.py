"""The first tabulation of an edgewise rotor map (model/rotor_map_2d.py): one process against
``table_workers()`` processes, in one run, on the shipped table's ψ grid and its first χ rows.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/map_tabulation.py [--rows 9] [--rotor lift|cruise]

Prints both wall times, their ratio, and whether the two tables are equal bit for bit (the ψ
columns march on their own). The full table has 33 rows; its time scales with the rows.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main():
    from evtol_planner.config import load_aircraft
    from evtol_planner.model import rotor_map_2d as M
    from evtol_planner.model.rotor_map import PSI_LIMIT_RAD

    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=9, help="χ rows of the shipped table (1-33)")
    ap.add_argument("--rotor", choices=["lift", "cruise"], default="lift")
    args = ap.parse_args()
    chi_all = M.table_chi_rad()
    if not 1 <= args.rows <= len(chi_all):
        ap.error(f"--rows: {args.rows} is outside 1-{len(chi_all)}")
    aircraft = load_aircraft()
    rotor = aircraft.lift_rotor if args.rotor == "lift" else aircraft.cruise_rotor
    psi = np.linspace(-PSI_LIMIT_RAD, PSI_LIMIT_RAD, int(round(2 * PSI_LIMIT_RAD / M.PSI_STEP_RAD)) + 1)
    chi = chi_all[:args.rows]
    workers = M.table_workers()
    times, tables = {}, {}
    for n in (1, workers):
        t0 = time.perf_counter()
        tables[n] = M.tabulate_edgewise_coefficients(rotor, rotor.radius_m, psi, chi, workers=n)
        times[n] = time.perf_counter() - t0
    equal = all(np.array_equal(a, b) for a, b in zip(tables[1], tables[workers]))
    print(f"{args.rotor} rotor, {len(psi)} x {len(chi)} points (of {len(psi)} x {len(chi_all)}): one process "
          f"{times[1]:.1f} s, {workers} processes {times[workers]:.1f} s, ratio {times[1] / times[workers]:.2f}x; "
          f"tables equal bit for bit: {equal}")


if __name__ == "__main__":
    main()
