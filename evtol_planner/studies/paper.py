"""The paper's two studies (section IV.B–C): spline refinement (Fig 5) and disk-loading
sensitivity (Fig 6), as sweeps of independent solves run on a local process pool or a Dask
cluster through the same code path, written incrementally so a sweep can resume.

Refinement error metric (stated in every output): for each N, the L2 norm over normalized time
τ = t/T ∈ [0, 1] (1001 points) of the difference between its three rotor-speed profiles and
the datum's (the finest N), divided by the L2 norm of the datum's profiles:

    e_N = ‖Ω_N(τ) − Ω_datum(τ)‖₂ / ‖Ω_datum(τ)‖₂        (all three rotors stacked)

plus the relative difference in E, and the same L2 measure on the three rotors' shaft-power
profiles (``power_relative_error``), which does not weigh the nearly free speeds of a lift rotor
that has handed over to the wing (it draws ~0 W at any low speed, P ∝ Ω³). Both profile
measures also see the transition time T, on which the energy is flat too (two N = 22 optima
5e-6 apart in E have T = 18.26 and 17.82 s): E is the well-conditioned measure (docs/status.md).
Disk loading DL = m g / (π r²) of the varied rotor.
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np


METRIC = ("L2 norm over normalized time tau = t/T (1001 points) of the difference of the three "
          "rotor-speed profiles from the datum's (finest N), relative to the datum's L2 norm")
POWER_METRIC = ("the same L2 measure on the three rotors' shaft-power profiles (one rotor of each group, "
                "linear between model points)")
DIAMETERS = {"cruise": np.round(np.arange(2.625, 4.25 + 1e-9, 0.125), 3),
             "lift": np.round(np.arange(2.625, 4.5 + 1e-9, 0.125), 3)}
PAPER_SENSITIVITY = {"cruise": 1.0, "lift": 0.5}   # % change in η per 10 % change in disk area

_CACHES = {}


POINT_TIME_LIMIT_S = 90.0   # one sweep point's solve (all its attempts) before it is recorded as failed


def solve_point(task: dict, warm: dict | None = None):
    """One point of a sweep (runs in a worker: a process of the pool or a Dask worker) →
    (record, warm start for the next point). ``warm`` is the previous point's optimum in its
    chain, its neighbour: a warm start, across a change of N too
    (TransitionProblem.warm_start_from). The NLP has several local optima of nearly equal
    energy, so a warm-started point is also solved from the initial guess and the lower
    successful energy is kept (``starts`` in the record lists both): the sweep then compares
    the best optimum found at every point instead of whichever basin the chain fell into.
    Built problems are kept per worker process, so a worker builds each structure once."""
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest, resolve_request

    key = task.get("config") or ""
    if key not in _CACHES:
        _CACHES[key] = ProblemCache(load_aircraft(task.get("config") or None))
    cache = _CACHES[key]
    ac = cache.aircraft
    t0 = time.perf_counter()
    limit = float(task.get("time_limit_s") or POINT_TIME_LIMIT_S)
    try:
        req = resolve_request(PlanRequest(num_control_points=task.get("control_points", 0),
                                          intervals=task.get("intervals", 0),
                                          lift_rotor_diameter_m=task.get("lift_rotor_diameter_m", 0.0),
                                          cruise_rotor_diameter_m=task.get("cruise_rotor_diameter_m", 0.0)), ac)
        problem = cache.get(req)
        starts = [("initial guess", None)]
        if warm is not None:
            starts.insert(0, ("neighbour", problem.warm_start_from(warm["control_points"], warm["z"])))
        solutions = []
        for name, z0 in starts:
            # (a warm start that failed has already been retried from the initial guess)
            if solutions and (time.perf_counter() > t0 + limit or len(solutions[-1][1].attempts or []) > 1):
                break
            solutions.append((name, problem.solve(req, initial_z=z0,
                                                  should_stop=lambda: time.perf_counter() > t0 + limit)))
    except Exception as exc:        # a failed point is a record, never the end of the sweep
        return dict(task, status=f"error: {exc}", success=False, wall_s=time.perf_counter() - t0), warm
    succeeded = [(n, s) for n, s in solutions if s.success]
    start, sol = (min(succeeded, key=lambda ns: ns[1].energy_j + ns[1].regularization_j) if succeeded
                  else solutions[0])
    from evtol_planner.model.dynamics import transition_efficiency
    eff = float(transition_efficiency(sol.request.mass_kg, ac.gravity_m_s2, sol.states[0], sol.states[-1], sol.energy_j))
    status = sol.status
    if status == "User_Requested_Stop":
        status = f"time limit ({limit:.0f} s) reached: {' → '.join(sol.attempts or [])}"
    record = dict(task, status=status, success=sol.success, energy_j=sol.energy_j, efficiency=eff,
                  duration_s=sol.duration_s, iterations=sol.iterations, wall_s=time.perf_counter() - t0,
                  warm_started=warm is not None, start=start, attempts=list(sol.attempts or []),
                  starts=[{"start": n, "status": s.status, "energy_j": s.energy_j, "iterations": s.iterations}
                          for n, s in solutions],
                  control_points_rad_s=sol.control_points_rad_s.tolist())
    if "rotor" in task:
        radius = 0.5 * task["diameter_m"]
        record["disk_loading_n_m2"] = sol.request.mass_kg * ac.gravity_m_s2 / (math.pi * radius**2)
    else:                           # refinement: the power profiles for its second metric
        record["time_fraction"] = (sol.time_s / sol.duration_s).tolist()
        record["power_w"] = sol.power_w.T.tolist()
    if not sol.success:
        return record, warm          # the next point starts from the last good optimum
    return record, {"control_points": sol.request.num_control_points, "z": sol.z}


# Fig 5's spline sizes, the paper's 4–24 (`--control-points` goes on to 96: docs/model.md
# "Control refinement")
REFINEMENT_CONTROL_POINTS = tuple(range(4, 25, 2))


def refinement_tasks(control_points, config=None, intervals=0):
    return [{"key": f"N={n}", "control_points": int(n), "config": config, "intervals": intervals}
            for n in sorted(control_points)]


def disk_loading_tasks(config=None, intervals=0, diameters=None):
    tasks = []
    for rotor in ("cruise", "lift"):
        for d in (diameters or DIAMETERS)[rotor]:
            tasks.append({"key": f"{rotor}={float(d):.3f}", "rotor": rotor, "diameter_m": float(d),
                          f"{rotor}_rotor_diameter_m": float(d), "config": config, "intervals": intervals})
    return tasks


def study_setup(kind: str, config=None, intervals=0, control_points=None, time_limit_s=None) -> dict:
    """run_sweep's arguments for a study: tasks, chains, seed and summary (every point's
    solve limited to ``time_limit_s``, default POINT_TIME_LIMIT_S)."""
    setup = _study_setup(kind, config, intervals, control_points)
    if time_limit_s:
        for t in setup["tasks"] + [setup["seed"]]:
            t["time_limit_s"] = float(time_limit_s)
    return setup


def _study_setup(kind, config, intervals, control_points):
    if kind == "refinement":
        tasks = refinement_tasks(control_points or REFINEMENT_CONTROL_POINTS, config, intervals)
        ns = [t["control_points"] for t in tasks]
        n0 = 8 if 8 in ns else min(ns)
        seed = next(t for t in tasks if t["control_points"] == n0)
        return {"tasks": tasks, "point_fn": solve_point, "summary_fn": refinement_summary, "seed": seed,
                "chains": lambda todo: refinement_chains(todo, n0)}
    if kind == "disk-loading":
        from evtol_planner.config import load_aircraft
        ac = load_aircraft(config)
        defaults = {"cruise": 2 * ac.cruise_rotor.radius_m, "lift": 2 * ac.lift_rotor.radius_m}
        return {"tasks": disk_loading_tasks(config, intervals), "point_fn": solve_point,
                "summary_fn": disk_loading_summary,
                "seed": {"key": "nominal", "config": config, "intervals": intervals},
                "chains": lambda todo: disk_loading_chains(todo, defaults)}
    raise ValueError(f"study: '{kind}' is not one of ['refinement', 'disk-loading']")


# ----------------------------------------------------------------------------------------------
# continuation chains
# ----------------------------------------------------------------------------------------------
def refinement_chains(tasks, seed_control_points=8):
    """Continuation in N from the seed (the default N): downwards one N at a time, upwards in
    two interleaved chains (N₀+2, N₀+6, … and N₀+4, N₀+8, …) so both cores refine."""
    below = sorted((t for t in tasks if t["control_points"] < seed_control_points), key=lambda t: -t["control_points"])
    above = sorted((t for t in tasks if t["control_points"] > seed_control_points), key=lambda t: t["control_points"])
    return [c for c in (below, above[0::2], above[1::2]) if c]


def disk_loading_chains(tasks, default_diameters_m: dict):
    """Continuation in the diameter outwards from the aircraft's own (the seed): for each
    rotor one chain down to the smallest diameter and one up to the largest, 0.125 m a step."""
    chains = []
    for rotor in ("cruise", "lift"):
        ours = [t for t in tasks if t.get("rotor") == rotor]
        d0 = default_diameters_m[rotor]
        chains.append(sorted((t for t in ours if t["diameter_m"] < d0), key=lambda t: -t["diameter_m"]))
        chains.append(sorted((t for t in ours if t["diameter_m"] >= d0), key=lambda t: t["diameter_m"]))
    return [c for c in chains if c]


# ----------------------------------------------------------------------------------------------
# analysis
# ----------------------------------------------------------------------------------------------
def _profiles(record, tau):
    from evtol_planner.ocp.splines import natural_spline_matrix
    cp = np.asarray(record["control_points_rad_s"])
    return np.maximum(natural_spline_matrix(cp.shape[1], tau) @ cp.T, 0.0)   # (len τ, 3)


def _power_profiles(record, tau):
    if "power_w" not in record:
        return None
    frac = np.asarray(record["time_fraction"])
    return np.stack([np.interp(tau, frac, p) for p in record["power_w"]], -1)     # (len τ, 3)


def _relative_l2(candidate, reference):
    return float(np.linalg.norm(candidate - reference) / np.linalg.norm(reference))


def refinement_summary(records, seed=None):
    ok = [r for r in records if r.get("success")]
    if not ok:
        return {"metric": METRIC, "monotone": None}
    datum = max(ok, key=lambda r: r["control_points"])
    tau = np.linspace(0.0, 1.0, 1001)
    ref, ref_power = _profiles(datum, tau), _power_profiles(datum, tau)
    for r in records:
        if not r.get("success"):
            r["relative_error"] = r["power_relative_error"] = None
            continue
        power = _power_profiles(r, tau)
        r["relative_error"] = None if r is datum else _relative_l2(_profiles(r, tau), ref)
        r["power_relative_error"] = (None if r is datum or power is None or ref_power is None
                                     else _relative_l2(power, ref_power))
        r["energy_rel_diff"] = (r["energy_j"] - datum["energy_j"]) / datum["energy_j"]
    others = [r for r in sorted(ok, key=lambda r: r["control_points"]) if r is not datum]

    def decreasing(values):
        return None if None in values else bool(all(a >= b for a, b in zip(values, values[1:])))

    return {"metric": METRIC, "power_metric": POWER_METRIC, "datum_control_points": datum["control_points"],
            "monotone": decreasing([r["relative_error"] for r in others]),
            "power_monotone": decreasing([r["power_relative_error"] for r in others]),
            "energy_monotone": decreasing([abs(r["energy_rel_diff"]) for r in others]),
            "errors": {r["key"]: r["relative_error"] for r in records},
            "power_errors": {r["key"]: r.get("power_relative_error") for r in records}}


def disk_loading_summary(records, seed=None):
    out = {"sensitivity_pct_eta_per_10pct_area": {}, "paper": PAPER_SENSITIVITY}
    for rotor in ("cruise", "lift"):
        rs = [r for r in records if r.get("rotor") == rotor and r.get("success")]
        if len(rs) < 2:
            continue
        area = np.array([math.pi * (0.5 * r["diameter_m"]) ** 2 for r in rs])
        eta = np.array([r["efficiency"] for r in rs])
        slope = np.polyfit(np.log(area), np.log(eta), 1)[0]        # η ∝ A^slope
        out["sensitivity_pct_eta_per_10pct_area"][rotor] = float(100 * (1.1**slope - 1))
    return out


def plot_refinement(records, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rs = [r for r in records if r.get("relative_error")]
    fig, ax = plt.subplots(figsize=(6, 4))
    n = [r["control_points"] for r in rs]
    ax.semilogy(n, [100 * r["relative_error"] for r in rs], "o-", label="rotor-speed profiles (L2, stated metric)")
    if all(r.get("power_relative_error") for r in rs):
        ax.semilogy(n, [100 * r["power_relative_error"] for r in rs], "^-", label="rotor-power profiles (L2)")
    ax.semilogy(n, [100 * abs(r["energy_rel_diff"]) for r in rs], "s--", label="energy |E − E_datum| / E_datum")
    ax.set_xlabel("control points N")
    ax.set_ylabel("relative difference vs finest N [%]")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    _save(fig, path)


def plot_disk_loading(records, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for rotor in ("cruise", "lift"):
        rs = [r for r in records if r.get("rotor") == rotor and r.get("success")]
        ax.plot([r["disk_loading_n_m2"] for r in rs], [100 * r["efficiency"] for r in rs], "o-", label=f"{rotor} rotor")
    ax.set_xlabel("disk loading [N/m²]")
    ax.set_ylabel("transition efficiency η [%]")
    ax.legend()
    ax.grid(alpha=0.3)
    _save(fig, path)


def _save(fig, path):
    import matplotlib.pyplot as plt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.tight_layout()
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
