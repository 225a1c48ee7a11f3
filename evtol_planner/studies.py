"""The paper's two studies (section IV.B–C): spline refinement (Fig 5) and disk-loading
sensitivity (Fig 6), as sweeps of independent solves run on a local process pool or a Dask
cluster through the same code path, written incrementally so a sweep can resume.

Refinement error metric (stated in every output): for each N, the L2 norm over normalized time
τ = t/T ∈ [0, 1] (1001 points) of the difference between its three rotor-speed profiles and
the datum's (the finest N), divided by the L2 norm of the datum's profiles:

    e_N = ‖Ω_N(τ) − Ω_datum(τ)‖₂ / ‖Ω_datum(τ)‖₂        (all three rotors stacked)

plus the relative difference in E. Disk loading DL = m g / (π r²) of the varied rotor.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

METRIC = ("L2 norm over normalized time tau = t/T (1001 points) of the difference of the three "
          "rotor-speed profiles from the datum's (finest N), relative to the datum's L2 norm")
DIAMETERS = {"cruise": np.round(np.arange(2.625, 4.25 + 1e-9, 0.125), 3),
             "lift": np.round(np.arange(2.625, 4.5 + 1e-9, 0.125), 3)}
PAPER_SENSITIVITY = {"cruise": 1.0, "lift": 0.5}   # % change in η per 10 % change in disk area

_CACHES = {}


def solve_point(task: dict) -> dict:
    """One solve of a sweep (runs in a worker: a process of the pool or a Dask worker). The
    worker keeps one ProblemCache per config, so consecutive points of the same structure
    warm-start from the previous optimum, their neighbour."""
    from .config import load_aircraft
    from .ocp.problem import PlanRequest, ProblemCache

    key = task.get("config") or ""
    if key not in _CACHES:
        _CACHES[key] = ProblemCache(load_aircraft(task.get("config") or None))
    cache = _CACHES[key]
    ac = cache.aircraft
    req = PlanRequest(num_control_points=task.get("control_points", 0), intervals=task.get("intervals", 0),
                      lift_rotor_diameter_m=task.get("lift_rotor_diameter_m", 0.0),
                      cruise_rotor_diameter_m=task.get("cruise_rotor_diameter_m", 0.0))
    t0 = time.perf_counter()
    try:
        sol = cache.solve(req)
    except Exception as exc:        # a failed point is a record, never the end of the sweep
        return dict(task, status=f"error: {exc}", success=False, wall_s=time.perf_counter() - t0)
    from .model.dynamics import transition_efficiency
    eff = float(transition_efficiency(sol.request.mass_kg, ac.gravity_m_s2, sol.states[0], sol.states[-1], sol.energy_j))
    record = dict(task, status=sol.status, success=sol.success, energy_j=sol.energy_j, efficiency=eff,
                  duration_s=sol.duration_s, iterations=sol.iterations, wall_s=time.perf_counter() - t0,
                  control_points_rad_s=sol.control_points_rad_s.tolist())
    if "rotor" in task:
        radius = 0.5 * task["diameter_m"]
        record["disk_loading_n_m2"] = sol.request.mass_kg * ac.gravity_m_s2 / (math.pi * radius**2)
    return record


def refinement_tasks(control_points, config=None, intervals=0):
    return [{"key": f"N={n}", "control_points": int(n), "config": config, "intervals": intervals}
            for n in control_points]


def disk_loading_tasks(config=None, intervals=0, diameters=None):
    tasks = []
    for rotor in ("cruise", "lift"):
        for d in (diameters or DIAMETERS)[rotor]:
            tasks.append({"key": f"{rotor}={float(d):.3f}", "rotor": rotor, "diameter_m": float(d),
                          f"{rotor}_rotor_diameter_m": float(d), "config": config, "intervals": intervals})
    return tasks


# ----------------------------------------------------------------------------------------------
# running a sweep
# ----------------------------------------------------------------------------------------------
def _chunks(tasks, workers):
    """Contiguous runs of tasks, one per worker, so each worker's consecutive solves are
    neighbours (warm starts)."""
    n = max(1, min(workers, len(tasks)))
    bounds = np.linspace(0, len(tasks), n + 1).astype(int)
    return [tasks[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def solve_chunk(tasks):
    return [solve_point(t) for t in tasks]


def run_sweep(tasks, out_path=None, workers=None, scheduler=None, resume=False, summary_fn=None,
              progress=sys.stderr, study=""):
    """Solves every task; returns the records in task order. Records are written to
    ``out_path`` (JSON, atomically replaced) as each chunk finishes; with ``resume`` the tasks
    already recorded there are skipped."""
    from .plan import atomic_write_text

    done = {}
    if resume and out_path and Path(out_path).exists():
        try:
            for r in json.loads(Path(out_path).read_text()).get("results", []):
                if r.get("success"):
                    done[r["key"]] = r
        except (json.JSONDecodeError, OSError) as exc:
            raise SystemExit(f"error: cannot resume from {out_path}: {exc}")
    todo = [t for t in tasks if t["key"] not in done]
    workers = workers or os.cpu_count() or 1
    t0 = time.monotonic()
    failures = 0

    def write():
        if out_path:
            records = [done[t["key"]] for t in tasks if t["key"] in done]
            payload = {"study": study, "complete": len(records) == len(tasks), "results": records}
            if summary_fn is not None and payload["complete"]:
                payload["summary"] = summary_fn(records)
            atomic_write_text(out_path, json.dumps(payload, indent=1))

    def report():
        n_done = len(done)
        elapsed = time.monotonic() - t0
        rate = (n_done - (len(tasks) - len(todo))) / elapsed if elapsed > 0 else 0
        eta = (len(tasks) - n_done) / rate if rate > 0 else float("nan")
        print(f"[{study}] {n_done}/{len(tasks)} done, {failures} failed, {elapsed:.0f} s, ETA {eta:.0f} s",
              file=progress, flush=True)

    chunks = _chunks(todo, workers if scheduler is None else len(todo))
    if scheduler is not None:
        from distributed import Client, as_completed
        client = Client(scheduler)
        futures = [client.submit(solve_chunk, c, pure=False) for c in chunks]
        iterator, close = as_completed(futures), client.close
    elif workers > 1 and len(chunks) > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed
        pool = ProcessPoolExecutor(max_workers=len(chunks))
        futures = [pool.submit(solve_chunk, c) for c in chunks]
        iterator, close = as_completed(futures), pool.shutdown
    else:
        futures = None
        iterator, close = ([solve_chunk(c)] for c in chunks), (lambda: None)
    try:
        for item in iterator:
            records = item if futures is None else item.result()
            for r in records:
                done[r["key"]] = r
                failures += not r.get("success")
            write()
            report()
    finally:
        close()
    write()
    return [done[t["key"]] for t in tasks if t["key"] in done]


# ----------------------------------------------------------------------------------------------
# analysis
# ----------------------------------------------------------------------------------------------
def _profiles(record, tau):
    from .ocp.splines import natural_spline_matrix
    cp = np.asarray(record["control_points_rad_s"])
    return np.maximum(natural_spline_matrix(cp.shape[1], tau) @ cp.T, 0.0)   # (len τ, 3)


def refinement_summary(records):
    ok = [r for r in records if r.get("success")]
    if not ok:
        return {"metric": METRIC, "monotone": None}
    datum = max(ok, key=lambda r: r["control_points"])
    tau = np.linspace(0.0, 1.0, 1001)
    ref = _profiles(datum, tau)
    for r in records:
        if not r.get("success"):
            r["relative_error"] = None
            continue
        r["relative_error"] = None if r is datum else float(np.linalg.norm(_profiles(r, tau) - ref) / np.linalg.norm(ref))
        r["energy_rel_diff"] = (r["energy_j"] - datum["energy_j"]) / datum["energy_j"]
    errors = [r["relative_error"] for r in sorted(ok, key=lambda r: r["control_points"]) if r is not datum]
    monotone = all(a >= b for a, b in zip(errors, errors[1:]))
    return {"metric": METRIC, "datum_control_points": datum["control_points"], "monotone": bool(monotone),
            "errors": {r["key"]: r["relative_error"] for r in records}}


def disk_loading_summary(records):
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
    ax.semilogy([r["control_points"] for r in rs], [100 * r["relative_error"] for r in rs], "o-")
    ax.set_xlabel("control points N")
    ax.set_ylabel("relative error vs finest N [%]")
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
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
