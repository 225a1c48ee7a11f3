"""The run's summary of a flight, from the states the sim published and the plans the planner
published: the text the run prints and the JSON of ``--summary-json`` hold the same figures."""
from __future__ import annotations

import json

import numpy as np

from evtol_planner.io import atomic_write_text
from evtol_planner.model.dynamics import horizontal_speed_m_s as _horizontal_speed


def plan_in_force(plan, plans):
    """The plan in force at the end of a flight: the last successful re-plan to take over (the
    latest start time) among ``plans``, else the goal's ``plan``. Its end is the plan's end,
    where the flown final speed is taken; after it the sim holds the final setpoint."""
    return max([p for p in plans if p.success] or [plan], key=lambda p: p.start_time_s)


def summarize(plan, plans, flown, fly_s, replans, faults, closed_loop) -> dict:
    """``plan``: the goal's result plan (TransitionPlan); ``plans``: every plan published (the
    re-plans among them); ``flown``: AircraftState messages on the plan's time axis up to
    ``fly_s``; ``replans``: (latency, status) per re-plan from the action feedback."""
    t_plan = np.array(plan.time_s)
    final = flown[-1]
    last = plan_in_force(plan, plans)
    planned_final = _horizontal_speed(last.u_m_s[-1], last.w_m_s[-1], last.theta_rad[-1])
    target_altitude_m = plan.h_m[0]
    h = np.array([s.h_m for s in flown])
    deviation = h - np.interp([s.plan_time_s for s in flown], t_plan, np.array(plan.h_m))
    latencies = np.array([lat for lat, _ in replans])
    pct = (lambda q: float(np.percentile(latencies, q))) if latencies.size else (lambda q: None)
    return {
        "execution_mode": "closed_loop" if closed_loop else "open_loop",
        "flown_s": float(final.plan_time_s), "plan_end_s": float(last.start_time_s + last.duration_s),
        "final_speed_m_s": float(_horizontal_speed(final.u_m_s, final.w_m_s, final.theta_rad)),
        "final_airspeed_m_s": float(final.airspeed_m_s),
        "planned_final_speed_m_s": float(planned_final),
        "max_altitude_deviation_m": float(np.max(np.abs(h - target_altitude_m))),
        "max_deviation_from_first_plan_m": float(np.max(np.abs(deviation))),
        "energy_j": float(final.energy_j), "planned_energy_j": float(plan.energy_j),
        "replans": int(len(replans)), "failed_replans": int(sum(1 for _, st in replans if not _converged(st))),
        "replan_latency_s": {"p50": pct(50), "p95": pct(95), "max": float(latencies.max()) if latencies.size else None},
        "faults": list(faults), "states": len(flown),
        "fly_s": float(fly_s),
    }


def _converged(status: str) -> bool:
    return status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def print_summary(s: dict):
    mode = s["execution_mode"].replace("_", " ")
    print(f"[run] flown {s['flown_s']:.2f} s of {s['plan_end_s']:.2f} s ({mode}, {s['states']} states)")
    print(f"[run]   horizontal speed: planned {s['planned_final_speed_m_s']:.2f} m/s, flown "
          f"{s['final_speed_m_s']:.2f} m/s (airspeed {s['final_airspeed_m_s']:.2f} m/s)")
    print(f"[run]   altitude: worst deviation {s['max_altitude_deviation_m']:.2f} m from the target altitude, "
          f"{s['max_deviation_from_first_plan_m']:.2f} m from the first plan")
    print(f"[run]   energy flown {s['energy_j'] / 1e6:.3f} MJ (first plan {s['planned_energy_j'] / 1e6:.3f} MJ)")
    if s["execution_mode"] == "closed_loop":
        lat = s["replan_latency_s"]
        text = (f", latency p50 {lat['p50']:.3f} s, p95 {lat['p95']:.3f} s, max {lat['max']:.3f} s"
                if s["replans"] else "")
        print(f"[run]   re-plans: {s['replans']} ({s['failed_replans']} failed){text}")


def write_summary_json(path, summary: dict):
    atomic_write_text(path, json.dumps(summary, indent=1))
