"""The nominal plan (planned with axial-flow rotor maps) against the edgewise rotor model.

    .venv/bin/python benchmarks/edgewise_rescore.py [--out benchmarks/results/edgewise_rescore/DATE.md]

Two measures of what the axial model leaves out (model/edgewise.py):
  1. Rescored on the planned path: at every plan point the rotor speeds that give the same
     forces in edgewise flow (each lift rotor its planned thrust; the cruise rotor its planned
     thrust plus the lift rotors' H-forces, so the x-force is unchanged), and their shaft power:
     the energy the same trajectory costs with translational lift and H-forces.
  2. Flown open loop: the plan's rotor speeds through the edgewise numeric model (DOP853,
     rtol 1e-6): how far the aircraft leaves the plan when nothing corrects it.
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


def _speed_for_thrust(rotor, thrust, axial, edgewise, rho, omega0):
    """Ω per point at which the edgewise model gives ``thrust`` (secant from the planned Ω)."""
    from evtol_planner.model.edgewise import edgewise_rotor_loads

    first = edgewise_rotor_loads(rotor, omega0, axial, edgewise, rho)
    omegas = [np.asarray(omega0, dtype=float), np.asarray(omega0, dtype=float) * 1.02 + 1.0]
    loads = edgewise_rotor_loads(rotor, omegas[1], axial, edgewise, rho, start=first.inflow)
    errors = [first.thrust_n - thrust, loads.thrust_n - thrust]
    for _ in range(25):
        denom = errors[-1] - errors[-2]
        step = np.where(np.abs(denom) > 1e-9, errors[-1] * (omegas[-1] - omegas[-2]) / np.where(denom == 0, 1, denom), 0.0)
        omega = np.clip(omegas[-1] - step, 0.0, 400.0)
        omegas.append(omega)
        loads = edgewise_rotor_loads(rotor, omega, axial, edgewise, rho, start=loads.inflow)
        errors.append(loads.thrust_n - thrust)
        if np.all(np.abs(errors[-1]) <= 1e-6 * (np.abs(thrust) + 10.0)):
            break
    return omegas[-1], loads


def main():
    from evtol_planner.config import load_aircraft
    from evtol_planner.model.atmosphere import density_kg_m3
    from evtol_planner.model.dynamics import rotor_axial_speeds_m_s, rotor_edgewise_speeds_m_s
    from evtol_planner.model.aircraft import evaluate_model
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.ocp.resimulate import resimulate, schedule_from_plan
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.request import PlanRequest

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    axial_ac = load_aircraft()
    edge_ac = dataclasses.replace(axial_ac, rotor_flow="edgewise")
    sol = ProblemCache(axial_ac).solve(PlanRequest())
    plan = plan_from_solution(sol, axial_ac)
    t, x, omega = np.asarray(sol.time_s), sol.states, sol.rotor_speed_rad_s
    planned = evaluate_model(axial_ac, x, omega)
    n = axial_ac.lift_rotors_per_group
    rho = density_kg_m3(x[:, 5])
    vx = rotor_axial_speeds_m_s(x[:, 0], x[:, 1])
    ve = rotor_edgewise_speeds_m_s(x[:, 0], x[:, 1])
    lines = [f"Nominal plan (default aircraft, axial maps): E = {plan.energy_j / 1e6:.3f} MJ, T = {plan.duration_s:.2f} s.",
             ""]
    t0 = time.perf_counter()
    lift, lift_power, h_lift = [], np.zeros((len(t), 2)), np.zeros((len(t), 2))
    for i in range(2):
        w, loads = _speed_for_thrust(axial_ac.lift_rotor, planned.rotor_thrust_n[:, i], vx[i], ve[i], rho, omega[:, i])
        lift.append(w)
        lift_power[:, i], h_lift[:, i] = loads.power_w, loads.h_force_n
    cruise_thrust = planned.rotor_thrust_n[:, 2] + n * h_lift.sum(axis=1)
    w_c, cruise = _speed_for_thrust(axial_ac.cruise_rotor, cruise_thrust, vx[2], ve[2], rho, omega[:, 2])
    power = n * lift_power.sum(axis=1) + cruise.power_w
    energy = float(np.trapezoid(power, t))
    lift_energy = float(np.trapezoid(n * lift_power.sum(axis=1), t))
    lift_energy_planned = float(np.trapezoid(n * planned.rotor_power_w[:, :2].sum(axis=1), t))
    cruise_energy_planned = float(np.trapezoid(planned.rotor_power_w[:, 2], t))
    planned_energy = float(np.trapezoid(planned.power_w, t))
    rescore_s = time.perf_counter() - t0
    lines += ["| on the planned path | lift rotors [MJ] | cruise rotor [MJ] | total [MJ] |", "|---|---|---|---|",
              f"| axial model (the plan) | {lift_energy_planned / 1e6:.3f} | {cruise_energy_planned / 1e6:.3f} | "
              f"{planned_energy / 1e6:.3f} |",
              f"| edgewise model, forces matched | {lift_energy / 1e6:.3f} | {(energy - lift_energy) / 1e6:.3f} | "
              f"{energy / 1e6:.3f} ({100 * (energy / planned_energy - 1):+.1f} %) |", "",
              f"Largest lift-rotor H-force on the path {np.abs(h_lift).max():.0f} N per rotor; the lift rotors' speeds "
              f"fall by up to {np.max(omega[:, :2] - np.stack(lift, 1)):.1f} rad/s for the same thrust "
              f"(rescored in {rescore_s:.0f} s).", ""]
    t1 = time.perf_counter()
    x0 = np.array([plan.states[k][0] for k in plan.states])
    flown = {name: resimulate(ac, schedule_from_plan(plan), plan.duration_s, x0, rtol=1e-6, atol=1e-6)
             for name, ac in (("axial", axial_ac), ("edgewise", edge_ac))}
    flight_s = time.perf_counter() - t1
    lines += ["| open loop, the plan's rotor speeds | E [MJ] | final speed [m/s] | final altitude − start [m] | "
              "largest altitude deviation [m] |", "|---|---|---|---|---|"]
    for name, r in flown.items():
        h = np.array(r["states"]["h_m"])
        lines.append(f"| {name} model | {r['energy_j'] / 1e6:.3f} | {r['final_speed_m_s']:.2f} | {h[-1] - h[0]:+.2f} | "
                     f"{np.abs(h - h[0]).max():.2f} |")
    lines += ["", f"(both flights in {flight_s:.0f} s)"]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        from evtol_planner.io import atomic_write_text
        atomic_write_text(args.out, text)


if __name__ == "__main__":
    main()
