"""Robustness study: N seeded scenarios of wind, gust, turbulence and mass mismatch, each flown
closed loop and open loop in fast mode (flight.py: the ROS run's simulator, disturbances and
guidance policy, the re-plans at the same plan-time instants), on the sweep loop of the other
studies (sweep.run_sweep: process pool or Dask, incremental JSON, resume).

Scenario ``i`` of study seed ``S`` draws from ``numpy.random.default_rng([S, i])``, so a
scenario is the same whichever worker flies it, in whichever order, and after a resume:

    gust amplitude       U(0, 7) m/s, direction vertical or horizontal (1/2 each)
    gust start, length   U(0.5, 12) s, U(1, 4) s   (inside the 17.4 s nominal transition)
    turbulence           Dryden (MIL-HDBK-1797, low altitude): light, moderate or severe
                         (1/3 each), its own seed U{0, …, 2³¹−1}
    steady wind          U(−5, 5) m/s along the flight direction
    mass factor          U(0.95, 1.05)

A mode succeeds when it stays inside the altitude band (±2 m) and ends within 1 m/s of the
final-speed target. The seed task is still air: the baseline of each mode's energy cost.
"""
from __future__ import annotations

import time

import numpy as np

from evtol_planner.closed_loop.guidance import GuidanceConfig

DRAW_RANGES = {"gust_m_s": (0.0, 7.0), "gust_start_s": (0.5, 12.0), "gust_length_s": (1.0, 4.0),
               "wind_x_m_s": (-5.0, 5.0), "mass_factor": (0.95, 1.05)}
GUST_DIRECTIONS = ("vertical", "horizontal")
TURBULENCE_INTENSITIES = ("light", "moderate", "severe")
BAND_M = 2.0
SPEED_TOLERANCE_M_S = 1.0
MODES = ("closed_loop", "open_loop")
MODE_KEYS = ("final_speed_error_m_s", "max_altitude_deviation_m", "energy_j", "replans", "failed_replans",
             "success", "final_speed_m_s", "duration_s", "faults")
REPLAN_RATE_HZ = GuidanceConfig().replan_rate_hz      # the planner node's default

_WORLDS = {}        # per worker process and config: the cache, the nominal plan, one simulator


def draw_scenario(seed: int, index: int) -> dict:
    """Scenario ``index`` of study ``seed``: a Disturbance's fields (module docstring)."""
    rng = np.random.default_rng([int(seed), int(index)])
    u = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in DRAW_RANGES.items()}
    return {"gust_m_s": u["gust_m_s"], "gust_direction": GUST_DIRECTIONS[int(rng.integers(2))],
            "gust_start_s": u["gust_start_s"], "gust_length_s": u["gust_length_s"],
            "turbulence": TURBULENCE_INTENSITIES[int(rng.integers(3))], "seed": int(rng.integers(2**31)),
            "wind_x_m_s": u["wind_x_m_s"], "mass_factor": u["mass_factor"]}


def robustness_tasks(scenarios: int, seed: int, config=None, replan_rate_hz: float = REPLAN_RATE_HZ) -> list:
    """The scenarios as sweep tasks, flown with re-plans at ``replan_rate_hz`` (the ROS run's
    default unless a user studies another rate)."""
    from evtol_planner.request import RequestError
    GuidanceConfig(replan_rate_hz=replan_rate_hz)            # refuses a rate out of its range
    if not (isinstance(scenarios, int) and scenarios >= 1):
        raise RequestError("--scenarios", scenarios, "[1, ∞)")
    if not (isinstance(seed, int) and 0 <= seed < 2**31):
        raise RequestError("--seed", seed, "[0, 2147483647]")
    return [{"key": f"scenario {i:04d}", "index": i, "config": config, "replan_rate_hz": float(replan_rate_hz),
             "disturbance": draw_scenario(seed, i)} for i in range(scenarios)]


def still_air_task(config=None, replan_rate_hz: float = REPLAN_RATE_HZ) -> dict:
    """The seed task: still air, each mode's energy baseline."""
    return {"key": "still air", "index": -1, "config": config, "replan_rate_hz": float(replan_rate_hz),
            "disturbance": {}}


def study_parameters(seed: int, config=None, replan_rate_hz: float = REPLAN_RATE_HZ) -> dict:
    """What the tasks are made from: a resume must match it. Not their number: scenario i is
    the same in a study of any size, so a resume may extend a study."""
    return {"seed": seed, "config": config, "replan_rate_hz": float(replan_rate_hz)}


def sweep_arguments(scenarios: int, seed: int, config=None, replan_rate_hz: float = REPLAN_RATE_HZ) -> dict:
    """sweep.run_sweep's arguments for the study: its tasks, point function, summary, chains
    (every scenario its own), the still-air seed and the parameters a resume must match."""
    from evtol_planner.studies.sweep import independent_chains
    return {"tasks": robustness_tasks(scenarios, seed, config, replan_rate_hz), "point_fn": fly_scenario,
            "summary_fn": robustness_summary, "chains": independent_chains, "study": "robustness",
            "seed": still_air_task(config, replan_rate_hz), "parameters": study_parameters(seed, config, replan_rate_hz)}


def _world(config):
    if config not in _WORLDS:
        from evtol_planner.sim.simulator import Simulator

        from evtol_planner.config import load_aircraft
        from evtol_planner.closed_loop.flight import PHYSICS_RATE_HZ
        from evtol_planner.ocp.cache import ProblemCache
        from evtol_planner.request import PlanRequest, resolve_request
        ac = load_aircraft(config or None)
        cache = ProblemCache(ac)
        req = resolve_request(PlanRequest(), ac)
        sol = cache.solve(req)
        if not sol.success:
            raise RuntimeError(f"the nominal plan did not solve: {sol.status}")
        _WORLDS[config] = (cache, req, sol, Simulator(ac, 1.0 / PHYSICS_RATE_HZ, req.altitude_m))
    return _WORLDS[config]


def fly_scenario(task: dict, warm=None):
    """One scenario flown closed loop and open loop → (record, None). A scenario whose plan
    or flight raises is a failed record with its reason; the study goes on."""
    from evtol_planner.sim.disturbances import Disturbance

    from evtol_planner.closed_loop.flight import fly

    t0 = time.perf_counter()
    record = {"key": task["key"], "index": task["index"], "parameters": dict(task["disturbance"])}
    try:
        cache, req, sol, sim = _world(task.get("config"))
        disturbance = Disturbance.from_dict(task["disturbance"])
        iterations = 0
        for mode in MODES:
            config = GuidanceConfig(mode=mode, replan_rate_hz=task.get("replan_rate_hz", REPLAN_RATE_HZ))
            flight = fly(cache, req, sol, disturbance, config, simulator=sim)
            summary = flight.summary(req.final_speed_m_s, BAND_M, SPEED_TOLERANCE_M_S)
            record[mode] = {k: summary[k] for k in MODE_KEYS}
            # each failed re-plan is counted in failed_replans; the faults keep the rest
            record[mode]["faults"] = [f for f in summary["faults"] if not f.startswith("re-plan at")]
            record[mode]["replan_latency_s"] = summary["replan_latency_s"]
            iterations += sum(r.iterations for r in flight.guidance.replans)
    except Exception as exc:         # recorded, never the end of the study
        return dict(record, status=f"failed: {type(exc).__name__}: {exc}", success=False,
                    wall_s=time.perf_counter() - t0), None
    return dict(record, status="flown", success=True, iterations=iterations, wall_s=time.perf_counter() - t0), None


def _stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"p50": None, "p95": None, "max": None}
    return {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def robustness_summary(records, seed=None) -> dict:
    """p50, p95 and max of each figure per mode, success rates, and the energy cost against
    still air (``seed``: the still-air record)."""
    flown = [r for r in records if r.get("success")]
    out = {"scenarios": len(records), "flown": len(flown),
           "not_flown": {r["key"]: r.get("status") for r in records if not r.get("success")},
           "band_m": BAND_M, "speed_tolerance_m_s": SPEED_TOLERANCE_M_S}
    for mode in MODES:
        m = [r[mode] for r in flown]
        entry = {"success_rate": float(np.mean([x["success"] for x in m])) if m else None,
                 "abs_final_speed_error_m_s": _stats([abs(x["final_speed_error_m_s"]) for x in m]),
                 "max_altitude_deviation_m": _stats([x["max_altitude_deviation_m"] for x in m]),
                 "energy_j": _stats([x["energy_j"] for x in m]),
                 "replans": _stats([x["replans"] for x in m]),
                 "failed_replans": _stats([x["failed_replans"] for x in m])}
        if seed and seed.get("success"):
            still = seed[mode]["energy_j"]
            entry["still_air_energy_j"] = still
            entry["energy_cost_vs_still_air"] = _stats([x["energy_j"] / still - 1.0 for x in m])
        out[mode] = entry
    return out


def format_summary(summary: dict) -> list:
    """The summary as text lines."""
    lines = [f"{summary['flown']} of {summary['scenarios']} scenarios flown; success = inside ±{summary['band_m']:g} m "
             f"and within {summary['speed_tolerance_m_s']:g} m/s of the final speed"]

    def row(label, s, scale=1.0, fmt="{:.2f}"):
        if s["p50"] is None:
            return f"  {label:34s} –"
        return (f"  {label:34s} p50 {fmt.format(scale * s['p50'])}  p95 {fmt.format(scale * s['p95'])}  "
                f"max {fmt.format(scale * s['max'])}")
    for mode in MODES:
        e = summary[mode]
        rate = "–" if e["success_rate"] is None else f"{100 * e['success_rate']:.1f} %"
        lines.append(f"{mode.replace('_', ' ')}: success {rate}")
        lines.append(row("max altitude deviation [m]", e["max_altitude_deviation_m"]))
        lines.append(row("|final-speed error| [m/s]", e["abs_final_speed_error_m_s"]))
        lines.append(row("energy [MJ]", e["energy_j"], 1e-6, "{:.3f}"))
        if "energy_cost_vs_still_air" in e:
            lines.append(row("energy vs still air [%]", e["energy_cost_vs_still_air"], 100.0, "{:+.1f}"))
        if mode == "closed_loop":
            lines.append(row("re-plans (failed)", e["failed_replans"], 1.0, "{:.0f}"))
    for key, status in summary["not_flown"].items():
        lines.append(f"not flown: {key}: {status}")
    return lines


def plot_robustness(records, path, seed=None):
    """CDFs of the maximum altitude deviation and the final-speed error, open against closed
    loop, and the energy cost against the gust amplitude."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    from evtol_planner.studies.paper import _save
    flown = [r for r in records if r.get("success")]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    style = {"closed_loop": ("C0", "closed loop"), "open_loop": ("C3", "open loop")}
    for mode, (color, label) in style.items():
        for ax, key, f in ((axes[0], "max_altitude_deviation_m", float),
                           (axes[1], "final_speed_error_m_s", abs)):
            v = np.sort([f(r[mode][key]) for r in flown])
            ax.step(v, np.arange(1, len(v) + 1) / max(1, len(v)), where="post", color=color, label=label)
        gust = [r["parameters"]["gust_m_s"] for r in flown]
        if seed and seed.get("success"):
            cost = [100 * (r[mode]["energy_j"] / seed[mode]["energy_j"] - 1) for r in flown]
            axes[2].set_ylabel("energy vs still air [%]")
        else:
            cost = [r[mode]["energy_j"] / 1e6 for r in flown]
            axes[2].set_ylabel("energy [MJ]")
        axes[2].scatter(gust, cost, s=12, color=color, alpha=0.7, label=label)
    axes[0].axvline(BAND_M, color="k", ls="--", lw=1)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("max altitude deviation [m]")
    axes[1].axvline(SPEED_TOLERANCE_M_S, color="k", ls="--", lw=1)
    axes[1].set_xscale("log")
    axes[1].set_xlabel("|final-speed error| [m/s]")
    for ax in axes[:2]:
        ax.set_ylabel("fraction of scenarios")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[2].set_xlabel("1-cosine gust amplitude [m/s]")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.suptitle(f"robustness: {len(flown)} scenarios, closed loop against open loop (fast mode)")
    _save(fig, path)
