"""Wall time of the studies: serial (one process) vs parallel (process pool, all cores), in one run.

    .venv/bin/python benchmarks/studies.py [--study refinement|disk-loading|both] [--skip-serial]

Targets (issue 4, this 2-core machine): refinement (11 solves) ≤ 60 s, disk-loading (30 solves)
≤ 90 s. Prints each sweep's wall time, the ratio serial/parallel and the study's own result.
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
    from evtol_planner import studies as S
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        records = S.run_sweep(out_path=Path(tmp) / "s.json", workers=workers, study=study,
                              progress=open(os.devnull, "w"), **setup)
        wall = time.perf_counter() - t0
    return wall, records


def main():
    from evtol_planner import studies as S
    ap = argparse.ArgumentParser()
    ap.add_argument("--study", default="both", choices=["refinement", "disk-loading", "both"])
    ap.add_argument("--skip-serial", action="store_true")
    args = ap.parse_args()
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
