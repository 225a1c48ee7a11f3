"""``evtol-planner run``: the product end to end, as separate processes on loopback DDS.

planner node + sim node (+ recorder) are started, the sim with the disturbances asked for, a
goal with execute=true is sent through the action, the plan is flown open or closed loop, and
planned vs flown is summarized (text, and ``--summary-json``). SIGINT-safe: every child is
stopped (SIGINT, then SIGKILL after a grace period) on any exit path."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from . import names
from .config import DEFAULT_CONFIG

BIN = Path(sys.executable).parent
STALL_S = 10.0          # wall seconds without progress of the sim's plan time that end a flight early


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
    from sim_node.disturbances import Disturbance, DisturbanceError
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
    from sim_node.disturbances import Disturbance
    default = Disturbance().to_dict()
    out = []
    for name, value in disturbance.to_dict().items():
        if value != default[name]:
            text = "[" + ",".join(str(float(v)) for v in value) + "]" if isinstance(value, list) else (
                str(value) if isinstance(value, (int, str)) else str(float(value)))
            out += ["-p", f"{name}:={text}"]
    return out


def run(args) -> int:
    from sim_node.disturbances import DisturbanceError
    try:
        disturbance = disturbance_from_args(args)
        namespace = names.check_namespace(args.namespace)
    except (DisturbanceError, ValueError) as exc:
        print(f"evtol-planner run: error: {exc}", file=sys.stderr)
        return 2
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
            from .telemetry.recorder import new_recording_dir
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
        return _fly(args, children, record_dir, disturbance, namespace)
    finally:
        children.stop_all()
        if record_dir is not None:
            print(f"[run] recording: {record_dir}")
            _write_rerun(record_dir, config, args.spawn)


def _write_rerun(record_dir, config, spawn):
    """The Rerun review of the finished recording, beside the MCAP (a failure here is reported,
    the recording itself is already complete)."""
    from .config import load_aircraft
    from .telemetry.bag import RecordingError, find_mcap
    from .telemetry.rerun_export import export_rrd
    try:
        limits = load_aircraft(config).limits
        out = find_mcap(record_dir).with_suffix(".rrd")
        export_rrd(record_dir, out, spawn=spawn, limits=(limits.lift_power_max_w, limits.cruise_power_max_w))
        print("[run] opened a Rerun viewer" if spawn else f"[run] rerun: {out}")
    except (RecordingError, OSError, RuntimeError) as exc:
        print(f"[run] warning: no Rerun recording written: {exc}", file=sys.stderr)


def _fly(args, children, record_dir, disturbance, namespace="/") -> int:
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from .ros_main import wait_for_subscribers

    from evtol_msgs.action import PlanTransition
    from evtol_msgs.msg import AircraftState, TransitionPlan

    from .run_summary import plan_in_force, print_summary, summarize, write_summary_json

    rclpy.init()
    node = Node("run_client", namespace=namespace)
    states, plans, replans = [], [], []
    latest = [-1.0]          # the largest plan time flown so far

    def on_state(msg):
        states.append(msg)
        latest[0] = max(latest[0], msg.plan_time_s)
    node.create_subscription(AircraftState, names.SIM_STATE, on_state, 200)
    latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(TransitionPlan, names.LATEST_PLAN, lambda m: plans.append(m), latched)
    client = ActionClient(node, PlanTransition, names.PLAN_ACTION)
    faults = []             # (what happened, index into states when it happened, during the flight?)
    flying = [False]
    closed = bool(args.closed_loop)

    def supervise():
        for event in children.supervise():
            print(f"[run] fault: {event}", flush=True)
            faults.append((event, len(states), flying[0]))
        return faults

    def wait_for_planner():
        deadline = time.monotonic() + 60
        while not client.wait_for_server(timeout_sec=1.0):
            supervise()
            if time.monotonic() > deadline:
                return False
        return True

    try:
        if not wait_for_planner():
            print("[run] error: planner action server did not appear within 60 s", file=sys.stderr)
            return 4
        # the sim builds (on a fresh machine: compiles) its kernels before it subscribes; a plan
        # streamed before that would be flown from its middle, so wait for it
        if not wait_for_subscribers(node, [names.ROTOR_SETPOINTS], "sim", 300.0, supervise):
            print(f"[run] error: the sim did not subscribe to {node.resolve_topic_name(names.ROTOR_SETPOINTS)} "
                  "within 300 s", file=sys.stderr)
            return 4
        if record_dir is not None and not _wait_for_recorder(node, supervise, timeout_s=60.0):
            print("[run] error: the recorder did not subscribe to its topics within 60 s", file=sys.stderr)
            return 4
        goal = PlanTransition.Goal(final_speed_m_s=float(args.final_speed_m_s), execute=True,
                                   execution_mode="closed_loop" if closed else "open_loop")
        last = [0.0]

        def feedback(fb):
            f = fb.feedback
            if f.phase == "executing":
                replans.append((f.replan_latency_s, f.replan_status))
                flying[0] = True
            if time.monotonic() - last[0] > 2.0:
                last[0] = time.monotonic()
                if f.phase == "executing":
                    print(f"[run] closed loop: {f.replans} re-plans ({f.failed_replans} failed), last "
                          f"{f.replan_latency_s:.3f} s, {f.replan_status}", flush=True)
                else:
                    print(f"[run] solving: iteration {f.iteration}, E = {f.objective / 1e6:.3f} MJ, "
                          f"infeasibility {f.constraint_violation:.1e}, {f.elapsed_s:.1f} s", flush=True)

        result = None
        while result is None:
            # a restarted planner can look present in the graph before it serves (the dead one
            # lingers in discovery): resend until a server answers
            for _ in range(12):
                future = client.send_goal_async(goal, feedback_callback=feedback)
                rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
                if future.done():
                    break
                supervise()
            else:
                print("[run] error: the planner did not answer the goal within 120 s", file=sys.stderr)
                return 4
            handle = future.result()
            if not handle.accepted:
                print("[run] error: goal rejected by the planner", file=sys.stderr)
                return 4
            result_future = handle.get_result_async()
            planner_restarts = children.restarts.get("planner", 0)
            while not result_future.done():
                rclpy.spin_once(node, timeout_sec=0.1)
                supervise()
                late = _gust_past_the_end(disturbance, plans)
                if late:        # closed loop: the goal is flying; stop it before the gust would be missed
                    handle.cancel_goal_async()
                    print(f"[run] error: {late}", file=sys.stderr)
                    return 2
                if children.restarts.get("planner", 0) != planner_restarts:
                    break           # the planner died mid-solve: ask the new one again
            if result_future.done():
                result = result_future.result().result
            else:
                print("[run] the planner was restarted during the solve; sending the goal again", flush=True)
                if not wait_for_planner():
                    print("[run] error: the restarted planner did not come up within 60 s", file=sys.stderr)
                    return 4
        print(f"[run] plan: {result.message}", flush=True)
        if not result.success:
            return 3
        plan = result.plan
        late = _gust_past_the_end(disturbance, [plan])
        if late:
            print(f"[run] error: {late}", file=sys.stderr)
            return 2
        in_force = plan_in_force(plan, plans)
        end_s = in_force.start_time_s + in_force.duration_s
        fly_s = end_s if args.fly_seconds <= 0 else min(args.fly_seconds, end_s)
        flown_to = lambda: latest[0]
        if not closed:
            print(f"[run] flying {fly_s:.1f} s of plan time ...", flush=True)
        flying[0] = True
        # until the sim's states reach the end: at the sim's pace, not the wall clock's (a sim
        # slowed by a loaded machine, or restarted, flies on), but no longer than STALL_S of
        # wall time without progress
        progress = (flown_to(), time.monotonic())
        while flown_to() < fly_s:
            rclpy.spin_once(node, timeout_sec=0.1)
            supervise()
            now = time.monotonic()
            if flown_to() > progress[0]:
                progress = (flown_to(), now)
            elif now - progress[1] > STALL_S:
                print(f"[run] the sim's plan time stayed at {max(progress[0], 0.0):.2f} s for {STALL_S:.0f} s: "
                      "summarizing what was flown", flush=True)
                break
        # the summary covers the flight up to the first fault during it (a restarted sim
        # starts over from hover; a restarted planner no longer streams this plan)
        cut = min([i for _, i, in_flight in faults if in_flight], default=len(states))
        flown = [s for s in states[:cut] if 0.0 <= s.plan_time_s <= fly_s + 1e-6]
        if not flown:
            print(f"[run] error: no {node.resolve_topic_name(names.SIM_STATE)} received", file=sys.stderr)
            return 5
        summary = summarize(plan, plans, flown, fly_s, replans, [e for e, _, _ in faults], closed)
        print_summary(summary)
        if args.summary_json:
            write_summary_json(args.summary_json, summary)
        if faults:
            print(f"[run] {len(faults)} fault(s) during the run (the summary stops at the first in flight):")
            for event, _, _ in faults:
                print(f"[run]   {event}")
            print(f"[run]   {node.resolve_topic_name(names.SIM_STATE)} messages after the last fault: "
                  f"{len(states) - faults[-1][1]}")
            return 6
        return 0
    finally:
        node.destroy_node()
        rclpy.shutdown()


def _gust_past_the_end(disturbance, plans):
    """The error when the gust starts after the first plan's end (it would never be flown)."""
    first = next((p for p in plans if p.success and p.start_time_s == 0.0), None)
    if first is not None and disturbance.gust_m_s and disturbance.gust_start_s >= first.duration_s:
        return (f"field 'gust_start_s' = {disturbance.gust_start_s} is outside the allowed range "
                f"[0, {first.duration_s:.2f}) (the plan's duration)")
    return None


def _wait_for_recorder(node, supervise, timeout_s) -> bool:
    """The recorder subscribed to every recorded topic, so that nothing published from the
    goal on (solver feedback included) is missed."""
    from .ros_main import wait_for_subscribers
    from .telemetry.recorder import TOPICS

    if not wait_for_subscribers(node, [topic for topic, _ in TOPICS], names.RECORDER_NODE, timeout_s, supervise):
        return False
    time.sleep(0.3)      # let the publishers' side of discovery catch up as well
    return True
