"""Wall time of the studies: serial (one process) vs parallel (process pool, all cores), in one run.

    .venv/bin/python benchmarks/studies.py [--study refinement|disk-loading|both] [--skip-serial]
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/studies.py --study robustness [--scenarios 200] [--out PREFIX]

Targets (this 2-core machine): refinement (11 solves) ≤ 60 s, disk-loading (30 solves) ≤ 90 s,
robustness 100 scenarios ≤ 15 min on the pool. Prints each sweep's wall time, the ratio
serial/parallel and the study's own result. The robustness study is timed on the pool only:
its serial baseline is the sum of the scenarios' own wall times in the same run (the ratio is
the pool's speed-up); with --out it keeps PREFIX.json and PREFIX.png.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def timed(study, workers, setup):
    from evtol_planner.studies.sweep import run_sweep
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        records = run_sweep(out_path=Path(tmp) / "s.json", workers=workers, study=study,
                            progress=open(os.devnull, "w"), **setup)
        wall = time.perf_counter() - t0
    return wall, records


def robustness(scenarios, out):
    import json

    from evtol_planner.studies import robustness as R
    from evtol_planner.studies.sweep import run_sweep
    workers = os.cpu_count()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(out + ".json") if out else Path(tmp) / "r.json"
        t0 = time.perf_counter()
        records = run_sweep(out_path=path, workers=workers, **R.sweep_arguments(scenarios, 0))
        wall = time.perf_counter() - t0
        saved = json.loads(path.read_text())
    if out:
        R.plot_robustness(records, out + ".png", saved.get("seed"))
    serial = sum(r.get("wall_s", 0.0) for r in records) + saved.get("seed", {}).get("wall_s", 0.0)
    per100 = wall * 100 / scenarios
    print(f"robustness: {scenarios} scenarios + still air on the pool ({workers} processes) {wall:.0f} s "
          f"= {per100 / 60:.1f} min per 100 (target 15 min: {per100 / 900:.2f}×); "
          f"serial-equivalent {serial:.0f} s, speed-up {serial / wall:.2f}; "
          f"mean scenario {serial / (scenarios + 1):.1f} s (both modes)")
    for line in R.format_summary(saved["summary"]):
        print(line)


def main():
    from evtol_planner.studies import paper as S
    ap = argparse.ArgumentParser()
    ap.add_argument("--study", default="both", choices=["refinement", "disk-loading", "both", "robustness"])
    ap.add_argument("--skip-serial", action="store_true")
    ap.add_argument("--scenarios", type=int, default=200)
    ap.add_argument("--out", help="robustness: keep PREFIX.json and PREFIX.png")
    args = ap.parse_args()
    if args.study == "robustness":
        return robustness(args.scenarios, args.out)
    studies = ["refinement", "disk-loading"] if args.study == "both" else [args.study]
    for study in studies:
        setup = S.study_setup(study)
        tasks, summary = setup["tasks"], setup["summary_fn"]
        target = {"refinement": 60, "disk-loading": 90}[study]
        par, records = timed(study, os.cpu_count(), setup)
        failed = [r["key"] for r in records if not r.get("success")]
        print(f"{study}: {len(tasks)} solves + seed, parallel ({os.cpu_count()} processes) {par:.1f} s "
              f"(target {target} s: {par / target:.2f}×), failed: {failed or 'none'}")
        print(f"  iterations per solve: {[r.get('iterations') for r in records]}")
        print(f"  result: {summary(records)}")
        if not args.skip_serial:
            ser, _ = timed(study, 1, setup)
            print(f"  serial {ser:.1f} s, serial/parallel = {ser / par:.2f}")


if __name__ == "__main__":
    main()
