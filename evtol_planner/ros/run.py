"""``evtol-planner run``: the product end to end, as separate processes on loopback DDS.

planner node + sim node (+ recorder) are started, the sim with the disturbances asked for, a
goal with execute=true is sent through the action, the plan is flown open or closed loop, and
planned vs flown is summarized (text, and ``--summary-json``; run_client.py, whose ExitCode is
the command's exit status). SIGINT-safe: every child is stopped (SIGINT, then SIGKILL after a
grace period) on any exit path."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from evtol_planner.ros import names
from evtol_planner.config import DEFAULT_CONFIG
from evtol_planner.ros.run_client import ExitCode, fly

BIN = Path(sys.executable).parent


def ros_environment():
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")   # keep DDS on loopback
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 200)))
    # IPOPT's linear algebra otherwise spins OpenMP threads (measured: 2 s of system time per
    # 15 iterations, no wall-time gain) on the core the real-time simulator needs
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


class Children:
    """The run's child processes. ``supervise`` restarts a planner or sim that died (up to
    MAX_RESTARTS each) and returns what happened, so the run keeps going and can report it."""

    MAX_RESTARTS = 3
    RESTARTABLE = ("planner", "sim")

    def __init__(self):
        self.procs = {}
        self.commands = {}
        self.restarts = {}
        self.started_at = time.monotonic()

    def start(self, name, argv, env):
        self.commands[name] = (argv, env)
        self.procs[name] = subprocess.Popen(argv, env=env, stdout=None, stderr=None, start_new_session=True)
        return self.procs[name]

    def supervise(self) -> list[str]:
        """Events (one line each) for children that exited since the last call."""
        events = []
        for name, proc in list(self.procs.items()):
            code = proc.poll()
            if code is None:
                continue
            at = time.monotonic() - self.started_at
            if name in self.RESTARTABLE and self.restarts.get(name, 0) < self.MAX_RESTARTS:
                self.restarts[name] = self.restarts.get(name, 0) + 1
                self.start(name, *self.commands[name])
                events.append(f"the {name} process exited with code {code} {at:.1f} s into the run; "
                              f"restarted it (restart {self.restarts[name]} of {self.MAX_RESTARTS})")
            else:
                del self.procs[name]
                if name in self.RESTARTABLE:
                    raise SystemExit(f"[run] error: the {name} process exited with code {code} and was "
                                     f"restarted {self.MAX_RESTARTS} times already; giving up")
                events.append(f"the {name} process exited with code {code} {at:.1f} s into the run; "
                              "continuing without it")
        return events

    def stop(self, name, grace_s=10.0):
        proc = self.procs.pop(name, None)
        if proc is None or proc.poll() is not None:
            return
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    def stop_all(self):
        for name in list(self.procs)[::-1]:
            self.stop(name)


def disturbance_from_args(args):
    """The sim's Disturbance from the run's flags (DisturbanceError names a bad field)."""
    from evtol_planner.sim.disturbances import Disturbance, DisturbanceError
    wind = (0.0, 0.0)
    if args.wind_m_s:
        try:
            wind = tuple(float(v) for v in args.wind_m_s.split(","))
            if len(wind) != 2:
                raise ValueError
        except ValueError:
            raise DisturbanceError(f"field 'wind_m_s' = {args.wind_m_s!r} is not 'U,W' (horizontal along the "
                                   "flight direction, a headwind negative; vertical, up positive; m/s)")
    if args.turbulence != "none" and args.seed is None:
        raise DisturbanceError("field 'seed' is missing: --turbulence needs --seed S (an integer in [0, 2147483647])")
    return Disturbance(wind_x_m_s=wind[0], wind_h_m_s=wind[1], gust_m_s=args.gust_m_s,
                       gust_direction=args.gust_direction, gust_start_s=args.gust_start_s,
                       gust_length_s=args.gust_length_s, turbulence=args.turbulence,
                       seed=-1 if args.seed is None else args.seed, mass_factor=args.mass_factor)


def sim_disturbance_parameters(disturbance) -> list[str]:
    """``-p name:=value`` for every field that is not its default."""
    from evtol_planner.sim.disturbances import Disturbance
    default = Disturbance().to_dict()
    out = []
    for name, value in disturbance.to_dict().items():
        if value != default[name]:
            text = "[" + ",".join(str(float(v)) for v in value) + "]" if isinstance(value, list) else (
                str(value) if isinstance(value, (int, str)) else str(float(value)))
            out += ["-p", f"{name}:={text}"]
    return out


def run(args) -> int:
    from evtol_planner.sim.disturbances import DisturbanceError
    try:
        disturbance = disturbance_from_args(args)
        namespace = names.check_namespace(args.namespace)
    except (DisturbanceError, ValueError) as exc:
        print(f"evtol-planner run: error: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    env = ros_environment()
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    children = Children()
    record_dir = None
    config = str(Path(args.config).resolve()) if args.config else str(DEFAULT_CONFIG)
    try:
        # an empty ROS parameter value does not parse: always pass a path
        # every node in the aircraft's namespace: its relative names (names.py) resolve there
        remap = ["-r", f"__ns:={namespace}"]
        if namespace != "/":         # one clock per aircraft (its sim's), for use_sim_time users too
            remap += ["-r", f"{names.CLOCK}:={namespace.rstrip('/')}{names.CLOCK}"]
        common = ["--ros-args", *remap, "-p", f"config:={config}", "-p",
                  f"real_time_factor:={float(args.real_time_factor)}"]
        if args.record:
            from evtol_planner.ros.recorder import new_recording_dir
            record_dir = new_recording_dir(args.record, args.name)
            children.start("recorder", [str(BIN / "evtol-recorder"), str(record_dir), args.name, "--ros-args", *remap],
                           env)
        children.start("planner", [str(BIN / "evtol-planner-node"), *common,
                                   "-p", f"default_intervals:={int(args.intervals)}"], env)
        children.start("sim", [str(BIN / "evtol-sim-node"), *common,
                               "-p", f"physics_rate_hz:={float(args.physics_rate_hz)}",
                               *sim_disturbance_parameters(disturbance)], env)
        print(f"[run] planner, sim{' and recorder' if record_dir else ''} started in namespace {namespace} "
              f"(ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, discovery LOCALHOST)", flush=True)
        return fly(args, children, record_dir, disturbance, namespace)
    finally:
        children.stop_all()
        if record_dir is not None:
            print(f"[run] recording: {record_dir}")
            _write_rerun(record_dir, config, args.spawn)


def _write_rerun(record_dir, config, spawn):
    """The Rerun review of the finished recording, beside the MCAP (a failure here is reported,
    the recording itself is already complete)."""
    from evtol_planner.config import load_aircraft
    from evtol_planner.telemetry.bag import RecordingError, find_mcap
    from evtol_planner.telemetry.rerun_export import export_rrd
    try:
        limits = load_aircraft(config).limits
        out = find_mcap(record_dir).with_suffix(".rrd")
        export_rrd(record_dir, out, spawn=spawn, limits=(limits.lift_power_max_w, limits.cruise_power_max_w))
        print("[run] opened a Rerun viewer" if spawn else f"[run] rerun: {out}")
    except (RecordingError, OSError, RuntimeError) as exc:
        print(f"[run] warning: no Rerun recording written: {exc}", file=sys.stderr)
