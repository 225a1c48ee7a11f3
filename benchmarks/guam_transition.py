"""The nominal transition of the GUAM lift+cruise configuration (tail, elevator, NASA GUAM mass
properties) against the placeholder configuration: E, T, the pitch history, and the shares of
pitch control between lift-rotor differential thrust and the elevator; and the checks of the
GUAM plan through the full model.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/guam_transition.py [--out STEM]   (default benchmarks/results/guam_transition/DATE)

Checks of the GUAM plan (an aircraft unstable in pitch, model/pitch_hold.py):
  - re-simulation with DOP853 (rtol 1e-8) through the numeric BEM, with the pitch hold;
  - the simulator (compiled RK4, 200 Hz) flying the plan with the pitch hold (flight.fly);
  - the same simulator flying the plan's elevator alone (no pitch hold): when the pitch error
    first exceeds 0.05 rad, the open-loop divergence.
Writes OUT.json, OUT.md and OUT.png. About 4 minutes (the DOP853 re-simulation is most of it).
"""
from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_path import run_stem  # noqa: E402

from evtol_planner.config import DEFAULT_CONFIG, load_aircraft  # noqa: E402
from evtol_planner.closed_loop.flight import fly  # noqa: E402
from evtol_planner.closed_loop.guidance import GuidanceConfig  # noqa: E402
from evtol_planner.io import atomic_write_text, write_json  # noqa: E402
from evtol_planner.ocp.cache import ProblemCache  # noqa: E402
from evtol_planner.model.pitch_hold import PitchHold  # noqa: E402
from evtol_planner.ocp.resimulate import compare, resimulate, schedule_from_plan  # noqa: E402
from evtol_planner.pitch_authority import pitch_authority  # noqa: E402
from evtol_planner.plan import plan_from_solution  # noqa: E402
from evtol_planner.request import PlanRequest, resolve_request  # noqa: E402

GUAM_CONFIG = ROOT / "evtol_planner" / "configs" / "lift_plus_cruise_guam.yaml"


def nominal(config_path):
    """(aircraft, request, cache, solution, plan, authority, solve times of 3 solves)."""
    ac = load_aircraft(config_path)
    req = resolve_request(PlanRequest(), ac)
    cache = ProblemCache(ac)
    times = []
    for _ in range(3):
        problem = cache.get(req)
        sol = problem.solve(req)          # cold: the initial guess every time
        times.append(sol.solve_time_s)
    plan = plan_from_solution(sol, ac)
    return ac, req, cache, sol, plan, pitch_authority(ac, plan), times


def divergence_time_s(ac, sol, threshold_rad=0.05):
    """The simulator flying the plan's controls and elevator alone: the first time the pitch
    error exceeds ``threshold_rad`` (None if it never does)."""
    from evtol_planner.sim.simulator import Simulator
    sim = Simulator(ac, 1 / 200, sol.request.altitude_m)
    schedule = schedule_from_plan(plan_from_solution(sol, ac), ac)
    steps = int(sol.duration_s * 200)
    t = np.arange(steps) / 200
    theta_plan = np.interp(t, sol.time_s, sol.states[:, 2])
    for k in range(0, steps, 8):
        if abs(sim.sim.state[2] - theta_plan[k]) > threshold_rad:
            return float(t[k])
        block = t[k:k + 8]
        sim.step_many(schedule(block), schedule.elevator_rad(block))
    return None


def summary_of(ac, sol, authority, times):
    theta = sol.states[:, 2]
    return {"config": ac.name, "mass_kg": ac.mass_kg, "pitch_inertia_kg_m2": ac.pitch_inertia_kg_m2,
            "energy_j": sol.energy_j, "duration_s": sol.duration_s, "iterations": sol.iterations,
            "status": sol.status, "solve_time_s": {"min": min(times), "max": max(times)},
            "theta_min_rad": float(theta.min()), "theta_max_rad": float(theta.max()),
            "final_theta_rad": float(theta[-1]),
            "elevator_min_rad": None if sol.elevator_rad is None else float(np.min(sol.elevator_rad)),
            "elevator_max_rad": None if sol.elevator_rad is None else float(np.max(sol.elevator_rad)),
            "pitch_authority": authority["summary"]}


def share_by_phase(sol, authority):
    """The mean lift-rotor share of the pitch control moment in each quarter of the transition."""
    share = authority["rotor_share"]
    tau = sol.time_s / sol.duration_s
    out = []
    for lo in (0.0, 0.25, 0.5, 0.75):
        sel = (tau >= lo) & (tau <= lo + 0.25) & np.isfinite(share)
        out.append(float(np.mean(share[sel])) if sel.any() else None)
    return out


def plot(path, runs):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for name, (ac, sol, authority) in runs.items():
        t = sol.time_s
        axes[0, 0].plot(t, np.degrees(sol.states[:, 2]), label=name)
        axes[0, 1].plot(t, sol.states[:, 0], label=name)
        axes[1, 1].plot(t, authority["rotor_share"], label=name)
        if sol.elevator_rad is not None:
            axes[1, 0].plot(t, np.degrees(sol.elevator_rad), label=f"{name}: elevator")
        for i, g in enumerate(("front", "rear")):
            axes[1, 0].plot(t, sol.rotor_speed_rad_s[:, i] / 10, ":", label=f"{name}: lift {g} Ω/10 (rad/s)")
    axes[0, 0].set_ylabel("pitch θ (deg)")
    axes[0, 1].set_ylabel("u (m/s)")
    axes[1, 0].set_ylabel("δ_e (deg), Ω/10")
    axes[1, 1].set_ylabel("lift-rotor share of pitch control")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Nominal transition: GUAM lift+cruise (tail, elevator) against the placeholder configuration")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else run_stem("guam_transition")
    results, runs = {}, {}
    for name, path in (("placeholder", DEFAULT_CONFIG), ("guam", GUAM_CONFIG)):
        ac, req, cache, sol, plan, authority, times = nominal(path)
        results[name] = summary_of(ac, sol, authority, times)
        results[name]["rotor_share_by_quarter"] = share_by_phase(sol, authority)
        runs[name] = (ac, sol, authority)
        print(f"{name}: E {sol.energy_j / 1e6:.4f} MJ, T {sol.duration_s:.2f} s, {sol.iterations} it, "
              f"solve {min(times):.2f}-{max(times):.2f} s, θ {np.degrees(sol.states[:, 2].min()):.1f} to "
              f"{np.degrees(sol.states[:, 2].max()):.1f} deg, rotor share by quarter "
              + ", ".join("-" if v is None else f"{v:.2f}" for v in results[name]["rotor_share_by_quarter"]))
        if name == "guam":
            guam = (ac, req, cache, sol, plan)
    ac, req, cache, sol, plan = guam
    t0 = time.perf_counter()
    resim = resimulate(ac, schedule_from_plan(plan, ac), plan.duration_s, sol.states[0], output_times=sol.time_s,
                       pitch_hold=PitchHold(), reference=(sol.time_s, sol.states))
    cmp = compare(plan, resim, ac)
    theta_err = np.abs(np.array(resim["states"]["theta_rad"]) - sol.states[:, 2]).max()
    results["guam_resimulation"] = {
        "method": "DOP853 rtol 1e-8 through the numeric BEM, with model/pitch_hold.PitchHold",
        "energy_rel_diff": cmp["energy_rel_diff"], "final_speed_rel_diff": cmp["final_speed_rel_diff"],
        "final_altitude_diff_m": cmp["final_altitude_diff_m"], "max_theta_error_rad": float(theta_err),
        "pitch_hold": resim["pitch_hold"], "violations": cmp["violations"],
        "wall_time_s": time.perf_counter() - t0}
    flight = fly(cache, req, sol, config=GuidanceConfig(mode="open_loop"))
    results["guam_simulator"] = {
        "method": "flight.fly open loop: compiled RK4 at 200 Hz, setpoints at 50 Hz, with the pitch hold",
        "energy_rel_diff": (flight.energy_j - sol.energy_j) / sol.energy_j,
        "final_speed_m_s": flight.final_speed_m_s, "max_altitude_deviation_m": flight.max_altitude_deviation_m,
        "max_feedback_elevator_rad": float(np.abs(flight.elevator_rad
                                                  - flight.guidance.reference.elevator_rad(flight.time_s)).max()),
        "faults": flight.faults}
    results["guam_open_loop_divergence_s"] = divergence_time_s(ac, sol)
    r, s = results["guam_resimulation"], results["guam_simulator"]
    print(f"GUAM re-simulation (DOP853, pitch hold): E {100 * r['energy_rel_diff']:+.4f} %, final speed "
          f"{100 * r['final_speed_rel_diff']:+.4f} %, final h {r['final_altitude_diff_m']:+.4f} m, max |Δθ| "
          f"{np.degrees(r['max_theta_error_rad']):.3f} deg, max feedback elevator "
          f"{np.degrees(r['pitch_hold']['max_feedback_elevator_rad']):.2f} deg ({r['wall_time_s']:.0f} s)")
    print(f"GUAM simulator (200 Hz, pitch hold): E {100 * s['energy_rel_diff']:+.3f} %, final speed "
          f"{s['final_speed_m_s']:.3f} m/s, max |Δh| {s['max_altitude_deviation_m']:.3f} m, max feedback elevator "
          f"{np.degrees(s['max_feedback_elevator_rad']):.2f} deg")
    print(f"GUAM without the pitch hold: pitch error > 0.05 rad at t = {results['guam_open_loop_divergence_s']} s")
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(results, out.with_suffix(".json"))
    plot(out.with_suffix(".png"), runs)
    lines = [f"# Nominal transition, GUAM against placeholder configuration ({datetime.date.today()})", "",
             "Reproduce: `OMP_NUM_THREADS=1 .venv/bin/python benchmarks/guam_transition.py`", "",
             "| | placeholder | GUAM |", "|---|---|---|"]
    p, g = results["placeholder"], results["guam"]
    rows = [("E (MJ)", lambda x: f"{x['energy_j'] / 1e6:.4f}"), ("T (s)", lambda x: f"{x['duration_s']:.2f}"),
            ("IPOPT iterations", lambda x: str(x["iterations"])),
            ("solve (s, 3 cold solves)", lambda x: f"{x['solve_time_s']['min']:.2f}-{x['solve_time_s']['max']:.2f}"),
            ("θ range (deg)", lambda x: f"{np.degrees(x['theta_min_rad']):.1f} to {np.degrees(x['theta_max_rad']):.1f}"),
            ("final θ (deg)", lambda x: f"{np.degrees(x['final_theta_rad']):.2f}"),
            ("δ_e range (deg)", lambda x: "-" if x["elevator_min_rad"] is None else
             f"{np.degrees(x['elevator_min_rad']):.1f} to {np.degrees(x['elevator_max_rad']):.1f}"),
            ("lift-rotor share of pitch control, by quarter of T",
             lambda x: ", ".join("-" if v is None else f"{v:.2f}" for v in x["rotor_share_by_quarter"])),
            ("smallest pitch margin (kN·m)", lambda x: f"{x['pitch_authority']['min_margin_nm'] / 1e3:.2f} at "
             f"{x['pitch_authority']['min_margin_time_s']:.1f} s ({x['pitch_authority']['min_margin_side']})")]
    lines += [f"| {label} | {fn(p)} | {fn(g)} |" for label, fn in rows]
    lines += ["", "GUAM plan through the full model:", "",
              f"- DOP853 re-simulation with the pitch hold: E {100 * r['energy_rel_diff']:+.4f} %, final speed "
              f"{100 * r['final_speed_rel_diff']:+.4f} %, final altitude {r['final_altitude_diff_m']:+.4f} m, "
              f"max |Δθ| {np.degrees(r['max_theta_error_rad']):.3f}°, max feedback elevator "
              f"{np.degrees(r['pitch_hold']['max_feedback_elevator_rad']):.2f}°.",
              f"- Simulator at 200 Hz with the pitch hold: E {100 * s['energy_rel_diff']:+.3f} %, final speed "
              f"{s['final_speed_m_s']:.3f} m/s, max |Δh| {s['max_altitude_deviation_m']:.3f} m, max feedback "
              f"elevator {np.degrees(s['max_feedback_elevator_rad']):.2f}°; faults: {s['faults'] or 'none'}.",
              f"- Without the pitch hold the pitch error passes 0.05 rad at t = "
              f"{results['guam_open_loop_divergence_s']} s: the airframe is unstable in pitch.", ""]
    atomic_write_text(out.with_suffix(".md"), "\n".join(lines))
    print(f"wrote {out}.json, .md, .png")


if __name__ == "__main__":
    main()
