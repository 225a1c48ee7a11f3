"""The subcommands of ``evtol-planner``: each takes the parsed arguments and returns the exit status."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np


def _print_plan_summary(plan, aircraft):
    from ..plan import PAPER_TABLE_4

    st = plan.states
    rows = [("transition efficiency η", f"{100 * plan.efficiency:.2f} %", f"{100 * PAPER_TABLE_4['efficiency']:.2f} %"),
            ("total energy E", f"{plan.energy_j / 1e6:.3f} MJ", f"{PAPER_TABLE_4['energy_j'] / 1e6:.2f} MJ"),
            ("transition time", f"{plan.duration_s:.2f} s", f"{PAPER_TABLE_4['duration_s']:.2f} s"),
            ("final x", f"{st['x_m'][-1]:.1f} m", f"{PAPER_TABLE_4['final_x_m']:.0f} m"),
            ("final horizontal speed", f"{plan.final_speed_m_s:.2f} m/s", "46 m/s"),
            ("max θ", f"{max(st['theta_rad']):.4f} rad", "0.1 rad (bound)"),
            ("peak lift power / rotor", f"{max(max(plan.power_w['lift_front']), max(plan.power_w['lift_rear'])) / 1e3:.1f} kW",
             f"≤ {aircraft.limits.lift_power_max_w / 1e3:.1f} kW"),
            ("peak cruise power", f"{max(plan.power_w['cruise']) / 1e3:.1f} kW", f"{aircraft.limits.cruise_power_max_w / 1e3:.1f} kW (saturated)")]
    if plan.electrical_energy_j:
        # the paper has shaft energy only; with a powertrain the plan minimizes the battery's
        rows[2:2] = [("battery energy (minimized)", f"{plan.electrical_energy_j / 1e6:.3f} MJ", "–"),
                     ("η on battery energy", f"{100 * plan.electrical_efficiency:.2f} %", "–")]
        rows[1] = ("total shaft energy E", *rows[1][1:])
    print(f"{'':28s} {'this plan':>16s} {'paper Table 4':>18s}")
    for name, ours, paper in rows:
        print(f"{name:28s} {ours:>16s} {paper:>18s}")
    s = plan.solver
    print(f"IPOPT: {s['status']} after {s['iterations']} iterations; build {s['build_time_s']:.2f} s + solve {s['solve_time_s']:.2f} s")


def cmd_plan(args):
    from ..config import load_aircraft
    from ..ocp.cache import ProblemCache
    from ..request import PlanRequest
    from dataclasses import replace

    from ..plan import plan_from_solution, write_csv, write_plan

    aircraft = load_aircraft(args.config)
    req = PlanRequest(final_speed_m_s=args.final_speed_m_s or 0.0, num_control_points=args.control_points or 0,
                      transcription=args.transcription, intervals=args.intervals or 0)

    def progress(p):
        if not args.quiet and (p.iteration % 10 == 0):
            print(f"  iter {p.iteration:4d}  E = {p.objective / 1e6:9.4f} MJ  infeasibility = {p.constraint_violation:.2e}  "
                  f"({p.elapsed_s:.1f} s)", file=sys.stderr, flush=True)

    solution = ProblemCache(aircraft).solve(req, on_progress=progress)
    plan = plan_from_solution(solution, aircraft)
    _print_plan_summary(plan, aircraft)
    from ..pitch_authority import pitch_authority
    authority = pitch_authority(aircraft, plan)
    plan = replace(plan, pitch_authority={k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in authority.items()})
    a = authority["summary"]
    print(f"pitch control margin: min {a['min_margin_nm'] / 1e3:.2f} kN·m ({a['min_margin_side']}) at "
          f"{a['min_margin_time_s']:.2f} s; differential thrust carries "
          f"{100 * (a['mean_rotor_share'] if a['mean_rotor_share'] is not None else 0):.0f} % of the control moment")
    if args.json:
        write_plan(plan, args.json)
    if args.csv:
        write_csv(plan, args.csv)
    if args.plot:
        from ..plots import plot_plan
        plot_plan(plan, aircraft, args.plot)
    return 0 if plan.success else 3


def cmd_simulate(args):
    from ..config import load_aircraft
    from ..model.dynamics import STATE_NAMES
    from ..model.pitch import tail_of
    from ..model.pitch_hold import PitchHold
    from ..ocp.resimulate import compare, resimulate, schedule_from_plan
    from ..ocp.splines import TabulatedSchedule
    from ..io import write_json
    from ..plan import read_control_csv, read_plan

    if not 1e-12 <= args.rtol <= 1e-3:
        from ..request import RequestError
        raise RequestError("--rtol", args.rtol, "[1e-12, 1e-3] (default 1e-8)")
    path = Path(args.input)
    if path.suffix.lower() == ".csv":
        aircraft = load_aircraft(args.config)
        t, speeds = read_control_csv(path)
        schedule, duration, plan = TabulatedSchedule(t - t[0], speeds), float(t[-1] - t[0]), None
        x0 = aircraft.initial_state()
    else:
        plan = read_plan(path)
        aircraft = load_aircraft(args.config or plan.config.get("source") or None)
        aircraft = aircraft.with_changes(plan.config.get("mass_kg"), plan.config.get("lift_rotor_diameter_m"),
                                         plan.config.get("cruise_rotor_diameter_m"))
        schedule, duration = schedule_from_plan(plan, aircraft), float(plan.duration_s)
        x0 = np.array([plan.states[n][0] for n in ("u_m_s", "w_m_s", "theta_rad", "q_rad_s", "x_m", "h_m")])
    hold = {}
    if plan is not None and tail_of(aircraft) is not None and not args.no_pitch_hold:
        # an airframe unstable in pitch diverges open loop from any model difference (docs/model.md)
        reference = (plan.time_s, np.stack([plan.states[n] for n in STATE_NAMES], -1))
        hold = {"pitch_hold": PitchHold(), "reference": reference}
    resim = resimulate(aircraft, schedule, duration, x0, rtol=args.rtol, atol=args.rtol, **hold)
    print(f"re-simulated {duration:.3f} s (DOP853, rtol {args.rtol:g}): E = {resim['energy_j'] / 1e6:.4f} MJ, "
          f"final speed {resim['final_speed_m_s']:.3f} m/s, final h {resim['states']['h_m'][-1]:.3f} m")
    if resim["unconverged_evaluations"]:
        first, last = resim["unconverged_time_span_s"]
        print(f"warning: {resim['unconverged_evaluations']} of {resim['solver']['iterations']} model evaluations "
              f"(t {first:.3f}-{last:.3f} s) left an annulus of the edgewise BEM unsolved: their loads are the "
              f"Newton iterate's")
    if hold:
        print(f"with the pitch hold on the elevator (model/pitch_hold.py): largest feedback "
              f"{math.degrees(resim['pitch_hold']['max_feedback_elevator_rad']):.2f} deg (--no-pitch-hold: without)")
    if plan is not None:
        cmp = compare(plan, resim, aircraft)
        resim["comparison"] = cmp
        print(f"vs plan: energy {100 * cmp['energy_rel_diff']:+.3f} %, final speed {100 * cmp['final_speed_rel_diff']:+.3f} %, "
              f"final altitude {cmp['final_altitude_diff_m']:+.3f} m")
        print("worst violations: " + ", ".join(f"{k} {v:.4g}" for k, v in cmp["violations"].items() if v is not None))
    if args.json:
        write_json(resim, args.json)
    return 0


def cmd_trim(args):
    from ..config import load_aircraft
    from ..trim import TrimError, cruise_trim

    aircraft = load_aircraft(args.config)
    try:
        trim = cruise_trim(aircraft, args.speed_m_s)
    except TrimError as exc:
        print(f"evtol-planner trim: {exc}", file=sys.stderr)
        return 3
    if args.json:
        print(json.dumps(trim.to_dict(), indent=1))
        return 0
    stability = "statically stable" if trim.pitch_stiffness_nm_per_rad < 0 else "statically unstable"
    print(f"cruise trim of {aircraft.name} at {trim.speed_m_s:g} m/s, lift rotors stopped:")
    print(f"  theta_rad                 {trim.theta_rad:.5f}  ({math.degrees(trim.theta_rad):.2f} deg)")
    print(f"  elevator_rad              {trim.elevator_rad:.5f}  ({math.degrees(trim.elevator_rad):.2f} deg)")
    print(f"  cruise_rotor_speed_rad_s  {trim.cruise_rotor_speed_rad_s:.3f}")
    print(f"  cruise_power_w            {trim.cruise_power_w:.0f}")
    print(f"  wing lift {trim.wing_lift_n:.0f} N, tail lift {trim.tail_lift_n:.0f} N; dM/dalpha "
          f"{trim.pitch_stiffness_nm_per_rad:.0f} N·m/rad ({stability})")
    return 0


def cmd_rotor(args):
    from ..config import load_rotor
    from ..model.atmosphere import density_kg_m3
    from ..model.coefficients import propeller_coefficients
    from ..model.edgewise import edgewise_rotor_loads
    from ..request import RequestError

    if args.density_kg_m3 is not None and not (math.isfinite(args.density_kg_m3) and args.density_kg_m3 > 0):
        raise RequestError("--density-kg-m3", args.density_kg_m3, "(0, inf) (default: ISA sea level)")
    for rpm in args.rpm:
        if not (math.isfinite(rpm) and 0 <= rpm <= 1e5):
            raise RequestError("--rpm", rpm, "[0, 100000]")
    for v in args.axial_speed_m_s:
        if not (math.isfinite(v) and abs(v) <= 1000):
            raise RequestError("--axial-speed-m-s", v, "[-1000, 1000]")
    for v in args.edgewise_speed_m_s:
        if not (math.isfinite(v) and 0 <= v <= 1000):
            raise RequestError("--edgewise-speed-m-s", v, "[0, 1000]")
    rotor = load_rotor(args.geometry)
    rho = args.density_kg_m3 if args.density_kg_m3 else float(density_kg_m3(0.0))
    records = []
    for rpm in args.rpm:
        for v in args.axial_speed_m_s:
            for ve in args.edgewise_speed_m_s:
                omega = rpm * np.pi / 30
                loads = edgewise_rotor_loads(rotor, omega, v, ve, rho, inflow=args.inflow)
                t, q, p = float(loads.thrust_n), float(loads.torque_nm), float(loads.power_w)
                c = propeller_coefficients(t, q, p, omega, rotor.radius_m, rho, v, ve)
                records.append({"rpm": rpm, "axial_speed_m_s": v, "edgewise_speed_m_s": ve,
                                "advance_ratio": c.advance_ratio,
                                "thrust_n": t, "torque_nm": q, "power_w": p, "h_force_n": float(loads.h_force_n),
                                "induced_velocity_m_s": float(loads.induced_velocity_m_s),
                                "converged": bool(loads.converged), "ct": c.thrust, "cq": c.torque, "cp": c.power,
                                "efficiency": c.efficiency})
    if args.json:
        from ..io import json_clean
        print(json.dumps(json_clean(records), indent=1))
    else:
        print(f"{'rpm':>8s} {'V m/s':>7s} {'Ve m/s':>7s} {'T N':>11s} {'Q N·m':>10s} {'P W':>11s} {'H N':>9s} "
              f"{'v_i m/s':>8s} {'CT':>9s} {'CP':>9s} {'eta':>7s}")
        for r in records:
            flag = "" if r["converged"] else "  (not converged: a stalled annulus has no steady solution here)"
            print(f"{r['rpm']:8.1f} {r['axial_speed_m_s']:7.2f} {r['edgewise_speed_m_s']:7.2f} {r['thrust_n']:11.2f} "
                  f"{r['torque_nm']:10.3f} {r['power_w']:11.1f} {r['h_force_n']:9.2f} {r['induced_velocity_m_s']:8.3f} "
                  f"{r['ct']:9.5f} {r['cp']:9.5f} {r['efficiency']:7.4f}{flag}")
    return 0


def cmd_run(args):
    from evtol_planner.ros.run import run
    return run(args)


def cmd_info(args):
    from ..telemetry.bag import recording_info
    info = recording_info(args.recording)
    print(f"{info.path}\n  duration {info.duration_s:.3f} s, {info.count} messages")
    width = max(len(t.topic) for t in info.topics) if info.topics else 0
    for t in info.topics:
        print(f"  {t.topic:<{width}s}  {t.type_name:<48s} {t.count:8d}")
    return 0


def cmd_rerun(args):
    from ..config import load_aircraft
    from ..telemetry.bag import find_mcap
    from ..telemetry.rerun_export import export_rrd
    lim = load_aircraft(args.config or None).limits
    out = args.output or find_mcap(args.recording).with_suffix(".rrd")
    export_rrd(args.recording, out, spawn=args.spawn, limits=(lim.lift_power_max_w, lim.cruise_power_max_w))
    print("opened a Rerun viewer" if args.spawn else f"wrote {out}")
    return 0


def cmd_recover(args):
    from ..telemetry.bag import recover
    info = recover(args.recording)
    print(f"recovered {info.count} messages ({info.duration_s:.3f} s) → {info.path}")
    return 0


def cmd_replay(args):
    from evtol_planner.ros.replay import replay
    sent = replay(args.recording, rate=args.rate, topics=args.topics, loop=args.loop, start_offset_s=args.start_offset,
                  wait_for_subscribers_s=args.wait_for_subscribers)
    print(f"replayed {sent} messages")
    return 0


def cmd_robustness(args):
    from evtol_planner.studies import robustness as R
    from evtol_planner.studies.sweep import StudyError, run_sweep

    if args.resume and args.seed is None:
        raise StudyError("--resume needs the --seed of the run it resumes (the scenarios are drawn from it)")
    seed = 0 if args.seed is None else args.seed
    rate = R.REPLAN_RATE_HZ if args.replan_rate_hz is None else args.replan_rate_hz
    setup = R.sweep_arguments(args.scenarios, seed, args.config, rate)
    out = args.json or "recordings/study_robustness.json"
    records = run_sweep(out_path=out, workers=args.workers, scheduler=args.scheduler, resume=args.resume, **setup)
    saved = json.loads(Path(out).read_text())
    for line in R.format_summary(saved["summary"]):
        print(line)
    if args.plot:
        R.plot_robustness(records, args.plot, saved.get("seed"))
    print(f"results: {out}")
    return 0 if all(r.get("success") for r in records) else 3


def cmd_study(args):
    from evtol_planner.studies import paper as S
    from evtol_planner.studies.sweep import run_sweep

    if args.kind == "robustness":
        return cmd_robustness(args)
    if not (math.isfinite(args.point_time_limit) and args.point_time_limit >= 0):
        from ..request import RequestError
        raise RequestError("--point-time-limit", args.point_time_limit,
                           f"a finite number of seconds ≥ 0 (0: {S.POINT_TIME_LIMIT_S:.0f} s)")
    setup = S.study_setup(args.kind, args.config, args.intervals, args.control_points, args.point_time_limit)
    summary = setup["summary_fn"]
    out = args.json or f"recordings/study_{args.kind.replace('-', '_')}.json"
    records = run_sweep(out_path=out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                        study=args.kind, **setup)
    result = summary(records)     # run_sweep has written it to ``out`` with the records
    if args.kind == "refinement":
        print(f"metric (speed): {S.METRIC}")
        print(f"metric (power): {S.POWER_METRIC}")
        print(f"{'N':>4s} {'speed error':>12s} {'power error':>12s} {'E [MJ]':>9s} {'ΔE vs datum':>12s}  status")

        def pct(r, key):
            if r.get(key) is None:
                return "datum" if r.get("success") and r.get("relative_error") is None else "–"
            return f"{100 * r[key]:.3f} %"

        for r in records:
            de = f"{100 * r.get('energy_rel_diff', 0.0):+.3f} %" if r.get("success") else "–"
            e = f"{r['energy_j'] / 1e6:.4f}" if r.get("success") else "–"
            print(f"{r['control_points']:4d} {pct(r, 'relative_error'):>12s} {pct(r, 'power_relative_error'):>12s} "
                  f"{e:>9s} {de:>12s}  {r['status']}")
        yes = {True: "yes", False: "no", None: "–"}
        print(f"monotone decrease of the speed-profile error: {yes[result.get('monotone')]}; of the power-profile "
              f"error: {yes[result.get('power_monotone')]}; of |ΔE|: {yes[result.get('energy_monotone')]}")
        if args.plot:
            S.plot_refinement(records, args.plot)
    else:
        print(f"{'rotor':>6s} {'D [m]':>6s} {'DL [N/m²]':>10s} {'η [%]':>7s} {'E [MJ]':>8s}  status")
        for r in records:
            ok = r.get("success")
            print(f"{r['rotor']:>6s} {r['diameter_m']:6.3f} {r.get('disk_loading_n_m2', float('nan')):10.1f} "
                  f"{100 * r['efficiency'] if ok else float('nan'):7.2f} {r['energy_j'] / 1e6 if ok else float('nan'):8.3f}  {r['status']}")
        for rotor, v in result["sensitivity_pct_eta_per_10pct_area"].items():
            print(f"{rotor}: {v:+.2f} % η per 10 % disk area (paper ≈ {S.PAPER_SENSITIVITY[rotor]} %)")
        if args.plot:
            S.plot_disk_loading(records, args.plot)
    print(f"results: {out}")
    return 0 if all(r.get("success") for r in records) else 3
