"""Optimizer wall time: NLP build and solve in fresh processes, solve alone, warm re-solve.

    .venv/bin/python benchmarks/plan.py [--runs 5] [--config default|paper_code|edgewise|both, or a comma list]
        [--transcription collocation|trapezoidal|paper|both] [--no-convergence] [--json OUT]

Targets (this 2-core machine): default collocation plan, build + solve in a fresh
process ≤ 3 s median; solve alone ≤ 1 s; warm re-solve ≤ 0.5 s. Compiled point functions are
cached on disk (evtol_planner/compiled.py): the first run on a machine compiles them, and
that one-off cost is reported separately, not in the medians. The rotor maps (model/rotor_map.py)
are cached on disk the same way. The same problem without the regularization (weight 0) runs in
the same process as the baseline of the ratios: what the unique optimum costs in time and E.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

FRESH = r"""
import json, time, sys
t0 = time.perf_counter()
from evtol_planner.config import CONFIG_DIR, load_aircraft
from evtol_planner.ocp.problem import TransitionProblem
from evtol_planner.request import PlanRequest, resolve_request
ac = load_aircraft(CONFIG_DIR / "{cfg}")
t_import = time.perf_counter() - t0
req = resolve_request(PlanRequest(transcription="{tr}"), ac)
t1 = time.perf_counter()
from evtol_planner.ocp.regularization import Regularization
prob = TransitionProblem(ac, req.num_control_points, req.transcription, req.intervals, regularization=Regularization(*{w}))
t2 = time.perf_counter()
sol = prob.solve(req)
t3 = time.perf_counter()
print(json.dumps({{"import_s": t_import, "build_s": t2 - t1, "solve_s": t3 - t2, "status": sol.status,
                  "iterations": sol.iterations, "energy_j": sol.energy_j}}))
"""

# the shipped configs by the names --config takes (edgewise: the default aircraft in edgewise flow,
# its 2-D maps tabulated on a machine's first use, ~5 min per rotor on two cores)
CONFIGS = {"default": "lift_plus_cruise.yaml", "paper_code": "lift_plus_cruise_paper_code.yaml",
           "edgewise": "lift_plus_cruise_edgewise.yaml"}


def fresh_process(cfg, transcription, weight):
    code = FRESH.format(cfg=CONFIGS[cfg], tr=transcription, w=weight)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def spread(values):
    return f"median {statistics.median(values):7.3f} s  (min {min(values):.3f}, max {max(values):.3f}, n={len(values)})"


def bench(cfg, transcription, runs, weight):
    from evtol_planner.config import CONFIG_DIR, load_aircraft
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.request import PlanRequest, resolve_request

    print(f"\n== config {cfg}, transcription {transcription}, regularization weights (w_Ω, w_T) {weight}")
    first = fresh_process(cfg, transcription, weight)       # also compiles the point functions if needed
    print(f"first fresh process (may include the one-off compile): build {first['build_s']:.2f} s, "
          f"solve {first['solve_s']:.2f} s, {first['status']}, {first['iterations']} it")
    fresh = [fresh_process(cfg, transcription, weight) for _ in range(runs)]
    total = [r["build_s"] + r["solve_s"] for r in fresh]
    print(f"fresh process build+solve : {spread(total)}")
    print(f"  of which build          : {spread([r['build_s'] for r in fresh])}")
    print(f"  imports (not counted)   : {spread([r['import_s'] for r in fresh])}")
    print(f"  IPOPT iterations        : {sorted({r['iterations'] for r in fresh})}, "
          f"E = {fresh[0]['energy_j'] / 1e6:.4f} MJ, {fresh[0]['status']}")
    ac = load_aircraft(CONFIG_DIR / CONFIGS[cfg])
    req = resolve_request(PlanRequest(transcription=transcription), ac)
    from evtol_planner.ocp.regularization import Regularization
    prob = TransitionProblem(ac, req.num_control_points, req.transcription, req.intervals,
                             regularization=Regularization(*weight))
    solves, sols = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        sols.append(prob.solve(req))
        solves.append(time.perf_counter() - t0)
    print(f"solve alone (NLP built)   : {spread(solves)}, attempts {sols[-1].attempts}")
    warm_req = resolve_request(PlanRequest(transcription=transcription, final_speed_m_s=46.0), ac)
    warm, warm_it = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        s = prob.solve(warm_req, initial_z=sols[-1].z)
        warm.append(time.perf_counter() - t0)
        warm_it.append(s.iterations)
    print(f"warm re-solve (V_f 45→46) : {spread(warm)}, {sorted(set(warm_it))} it, {s.attempts}")
    return {"config": cfg, "transcription": transcription, "weight": weight, "energy_j": sols[-1].energy_j,
            "fresh_total_s": total, "solve_s": solves,
            "warm_s": warm, "first": first, "iterations": [r["iterations"] for r in fresh]}


def convergence(runs):
    """The default plan against the converged optimum, and its solve time against the paper's N = 8
    in this process (docs/model.md "Control refinement"). The optimum: natural cubic splines
    refined in N on uniform knots past a knot per transcription interval (N = 96 > K = 60), then
    the transcription refined (K = 120): E* is the finest solve's E, and a Richardson
    extrapolation over N = 24, 48, 96 (ratio 2) checks it."""
    import math
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.request import PlanRequest, resolve_request

    ac = load_aircraft()
    default = resolve_request(PlanRequest(), ac)
    d = (default.num_control_points, default.intervals)
    print(f"\n== convergence of the default plan (N = {d[0]}, K = {d[1]})")
    rows = {}
    for n, k in dict.fromkeys(((8, 60), d, (24, 60), (32, 60), (48, 60), (96, 60), (96, 120))):
        prob = TransitionProblem(ac, n, "collocation", k)
        req = resolve_request(PlanRequest(num_control_points=n, intervals=k), ac)
        times, sol = [], None
        for _ in range(runs if (n, k) in ((8, 60), d, (32, 60)) else 1):
            t0 = time.perf_counter()
            sol = prob.solve(req)
            times.append(time.perf_counter() - t0)
        rows[(n, k)] = {"control_points": n, "intervals": k, "energy_j": sol.energy_j, "status": sol.status,
                        "iterations": sol.iterations, "solve_s": times}
        print(f"N = {n:3d}, K = {k:3d}: E = {sol.energy_j / 1e6:.4f} MJ, T = {sol.duration_s:.2f} s, "
              f"{sol.iterations} it, {sol.status}, solve {spread(times)}")
    e = {key: r["energy_j"] for key, r in rows.items()}
    e_star = e[(96, 120)]
    d1, d2 = e[(24, 60)] - e[(48, 60)], e[(48, 60)] - e[(96, 60)]
    richardson = None
    if d2 > 0 and d1 / d2 > 1:
        richardson = e[(96, 60)] - d2 / (d1 / d2 - 1)
        print(f"Richardson over N = 24, 48, 96: observed order {math.log2(d1 / d2):.1f}, E ≈ {richardson / 1e6:.4f} MJ")
    print(f"the finest grid moves E by {e[(96, 120)] / e[(96, 60)] - 1:+.4%} from K = 60 to 120: "
          f"E* = {e_star / 1e6:.4f} MJ")
    gaps = {key: e[key] / e_star - 1 for key in e}
    t = {key: statistics.median(r["solve_s"]) for key, r in rows.items()}
    cli = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(runs):
            t0 = time.perf_counter()
            subprocess.run([str(Path(sys.executable).parent / "evtol-planner"), "plan", "--quiet", "--json",
                            str(Path(tmp) / "plan.json")], check=True, capture_output=True, cwd=ROOT)
            cli.append(time.perf_counter() - t0)
    print(f"`evtol-planner plan --json` process, warm cache: {spread(cli)} (target ≤ 2 s)")
    print(f"default plan (N = {d[0]}): E {gaps[d]:+.3%} above E* (target ≤ 0.5 %), solve median {t[d]:.2f} s; "
          f"N = 32: {gaps[(32, 60)]:+.3%}, {t[(32, 60)]:.2f} s = {t[(32, 60)] / t[(8, 60)]:.2f}× the N = 8 solve")
    return {"rows": list(rows.values()), "converged_energy_j": e_star, "richardson_energy_j": richardson,
            "default_gap": gaps[d], "default_solve_s": t[d], "n8_solve_s": t[(8, 60)], "cli_process_s": cli}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--config", default="both", help="default, paper_code, edgewise, a comma list of them "
                    "(the first is the baseline of the ratios), or both (default,paper_code)")
    ap.add_argument("--transcription", default="both", choices=["collocation", "trapezoidal", "paper", "both"])

    ap.add_argument("--no-convergence", action="store_true", help="skip the default plan's convergence check")
    ap.add_argument("--json")
    args = ap.parse_args()
    configs = [c for part in args.config.split(",") for c in (("default", "paper_code") if part == "both" else (part,))]
    unknown = sorted(set(configs) - set(CONFIGS))
    if unknown:
        ap.error(f"--config: {', '.join(unknown)} is not one of {', '.join(CONFIGS)} or both")
    trs = ["collocation", "paper"] if args.transcription == "both" else [args.transcription]
    from evtol_planner.ocp.regularization import DEFAULT_REGULARIZATION as R
    weights = [(R.curvature_weight_j_per_rad2_s2, R.duration_weight_j_per_s2), (0.0, 0.0)]
    runs = [(c, t, w) for c in configs for t in trs for w in weights]
    results = [bench(c, t, args.runs, m) for c, t, m in runs]
    base = results[0]
    med = {k: statistics.median(base[k]) for k in ("fresh_total_s", "solve_s", "warm_s")}
    print(f"\nagainst the targets ({base['config']} {base['transcription']}, weight {base['weight']}): "
          f"fresh {med['fresh_total_s']:.2f} s / 3 s = {med['fresh_total_s'] / 3:.2f}×, "
          f"solve {med['solve_s']:.2f} s / 1 s = {med['solve_s']:.2f}×, "
          f"warm {med['warm_s']:.2f} s / 0.5 s = {med['warm_s'] / 0.5:.2f}×")
    for other in results[1:]:
        if (other["config"], other["transcription"]) == (base["config"], base["transcription"]):
            print("unregularized over regularized (same process): " + ", ".join(
                f"{k.replace('_s', '')} {statistics.median(other[k]) / med[k]:.2f}×" for k in med)
                  + f"; E {base['energy_j'] / other['energy_j'] - 1:+.2e} relative")
        elif other["transcription"] == base["transcription"] and other["weight"] == base["weight"]:
            print(f"{other['config']} over {base['config']} (same process): " + ", ".join(
                f"{k.replace('_s', '')} {statistics.median(other[k]) / med[k]:.2f}×" for k in med)
                  + f"; its solve {statistics.median(other['solve_s']):.2f} s / 1 s")
    converged = None if args.no_convergence else convergence(args.runs)
    if args.json:
        Path(args.json).write_text(json.dumps({"runs": results, "convergence": converged}, indent=1))


if __name__ == "__main__":
    main()
