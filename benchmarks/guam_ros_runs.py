"""The GUAM aircraft (unstable in pitch) planned, streamed and flown over ROS at real time,
``--runs`` times: per run the flown final speed and worst altitude deviation (the run's
summary), the pitch hold's largest feedback elevator (the flown elevator on sim/rotors against
the plan's at the same plan time), the planner's longest gap between setpoints and the sim's
stream warnings. Beside ``--load N`` busy processes, to see how the stream and the hold ride
out a loaded machine.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=65 .venv/bin/python benchmarks/guam_ros_runs.py --runs 5
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GUAM = ROOT / "evtol_planner" / "configs" / "lift_plus_cruise_guam.yaml"


def read_bag(bag: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    topics = {"/planner/rotor_setpoints": [], "/sim/rotors": [], "/planner/latest_plan": [], "/sim/state": []}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in topics:
                topics[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    return topics


def figures(folder: Path, summary: dict) -> dict:
    t = read_bag(next(folder.glob("*_guam")))
    plan = t["/planner/latest_plan"][-1]
    stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
    key = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
    plan_time = {key(m): m.plan_time_s for m in t["/sim/state"]}
    flown = np.array([(plan_time[key(r)], r.elevator_rad) for r in t["/sim/rotors"]
                      if 0 <= plan_time.get(key(r), -1.0) <= plan.duration_s])
    feedback = np.abs(flown[:, 1] - np.interp(flown[:, 0], plan.time_s, plan.elevator_rad))
    sent = np.array([stamp(m) for m in t["/planner/rotor_setpoints"]])
    return {"final_speed_m_s": summary["final_speed_m_s"], "max_altitude_deviation_m": summary["max_altitude_deviation_m"],
            "max_feedback_elevator_rad": float(feedback.max()), "median_feedback_elevator_rad": float(np.median(feedback)),
            "longest_setpoint_gap_s": float(np.diff(sent).max())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--load", type=int, default=0, help="busy processes beside the runs")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "65")
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.load)]
    rows = []
    try:
        for k in range(args.runs):
            with tempfile.TemporaryDirectory() as tmp:
                folder, summary = Path(tmp), Path(tmp) / "summary.json"
                proc = subprocess.run([str(Path(sys.executable).parent / "evtol-planner"), "run", "--config", str(GUAM),
                                       "--record", tmp, "--name", "guam", "--summary-json", str(summary)],
                                      capture_output=True, text=True, timeout=600)
                warnings = [line.split("]: ", 1)[-1][:90] for line in proc.stderr.splitlines()
                            if "[WARN]" in line and "[sim]" in line]
                if proc.returncode != 0:
                    rows.append({"run": k + 1, "failed": proc.returncode, "warnings": warnings})
                    continue
                row = {"run": k + 1, **figures(folder, json.loads(summary.read_text())), "warnings": warnings}
                rows.append(row)
            print(json.dumps(row), flush=True)
    finally:
        for b in burners:
            b.kill()
    print(f"\n| run | final speed (planned 50.00) | worst altitude deviation | largest feedback elevator "
          f"| longest setpoint gap | sim warnings |\n|---|---|---|---|---|---|")
    for r in rows:
        if "failed" in r:
            print(f"| {r['run']} | failed (exit {r['failed']}) | | | | {len(r['warnings'])} |")
            continue
        print(f"| {r['run']} | {r['final_speed_m_s']:.2f} m/s | {r['max_altitude_deviation_m']:.2f} m "
              f"| {r['max_feedback_elevator_rad']:.4f} rad | {r['longest_setpoint_gap_s']:.2f} s | "
              f"{'; '.join(r['warnings']) or 'none'} |")


if __name__ == "__main__":
    main()
