"""Simulator benchmark: physics throughput in fast mode, the CPU share that 200 Hz
real time needs, and the setpoint → state latency through ROS 2.

    .venv/bin/python benchmarks/sim.py [--latency-seconds 20] [--skip-latency]

Throughput: one RK4 step (BEM in all four stages) per call, timed over the default plan's
transition controls (benchmarks/data/plan_default_collocation.json, a frozen default plan: fold crossings,
retries and all) and in steady hover, for the compiled kernel and the numpy model (the
baseline, same process). Targets: ≥ 50× real time in fast mode at 200 Hz; < 25 % of a core
at 200 Hz real time; p99 setpoint → state latency ≤ 5 ms.

Latency: the sim node runs as its own process at 200 Hz, real time, publishing every step, at
its default telemetry rate (100 Hz) and at 50 Hz (an on-arrival setpoint is flown at once and
its state published at once, the sim then running up to one step ahead of the clock);
this process publishes setpoints to be applied on arrival (plan_time_s < 0), each with a
distinct front lift-rotor speed, and takes the latency of each as the time from its publish
call to the arrival of the first /sim/state that flew it (the /sim/state published with the
/sim/rotors message that carries that speed: the same stamp). The same probe against a bare
rclpy echo node (``--echo-floor``) measures what the two processes and DDS cost alone. The node's CPU time over
the window (from /proc) gives its share of a core.
"""
import argparse
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from evtol_planner.config import DEFAULT_CONFIG, PAPER_CODE_CONFIG, load_aircraft  # noqa: E402
from evtol_planner.plan import read_plan  # noqa: E402
from evtol_planner.model.aircraft import hover_trim  # noqa: E402
from evtol_planner.sim.simulator import Simulator  # noqa: E402

PLAN = ROOT / "benchmarks" / "data" / "plan_default_collocation.json"
RATE_HZ = 200.0


def _time_steps(sim, speeds, batch=1):
    """Per-step wall times: one ``step`` per setpoint, or ``step_many`` over ``batch`` steps
    (fast mode: the node flies the steps between two publishes in one call)."""
    costs = np.empty(len(speeds))
    for i in range(0, len(speeds), batch):
        t0 = time.perf_counter()
        if batch == 1:
            sim.set_rotor_speeds(speeds[i])
            sim.step()
        else:
            sim.step_many(speeds[i:i + batch])
        costs[i:i + batch] = (time.perf_counter() - t0) / len(speeds[i:i + batch])
    return costs


def _line(name, costs, sim):
    steps_per_s = 1.0 / costs.mean()
    return (f"{name:44s}: step {1e6 * np.median(costs):7.1f} µs median, {1e6 * costs.mean():8.1f} µs mean "
            f"(p99 {1e6 * np.percentile(costs, 99):7.1f} µs), {steps_per_s:6.0f} steps/s = "
            f"{steps_per_s / RATE_HZ:5.1f}× real time at {RATE_HZ:.0f} Hz; CPU at 200 Hz real time ≈ "
            f"{100 * RATE_HZ / steps_per_s:5.1f} % of a core; kernel retries {sim.retried_steps}, "
            f"numeric fallbacks {sim.fallback_steps}"), steps_per_s


def throughput():
    from evtol_planner.ocp.resimulate import schedule_from_plan

    lines, rates = [], {}
    cases = [("default", DEFAULT_CONFIG), ("paper_code", PAPER_CODE_CONFIG)]
    for name, path in cases:
        ac = load_aircraft(path)
        omega, _, _ = hover_trim(ac)
        hover = np.tile([omega, omega, 0.0], (2000, 1))
        for kind in ("compiled, batches of 16", "compiled", "numpy"):
            sim = Simulator(ac, step_s=1.0 / RATE_HZ, compiled=kind != "numpy")
            n = 60 if kind == "numpy" else 2000
            text, rate = _line(f"{name} hover ({kind})", _time_steps(sim, hover[:n], 16 if "batch" in kind else 1), sim)
            lines.append(text)
            rates[(name, "hover", kind)] = rate
        if name == "default" and PLAN.exists():
            plan = read_plan(PLAN)
            schedule = schedule_from_plan(plan)
            t = np.arange(0.0, float(plan.duration_s), 1.0 / RATE_HZ)
            speeds = schedule(t)
            for kind in ("compiled, batches of 16", "compiled", "numpy"):
                compiled = kind != "numpy"
                sim = Simulator(ac, step_s=1.0 / RATE_HZ, compiled=compiled)
                use = speeds if compiled else speeds[:60]
                text, rate = _line(f"default transition ({kind})", _time_steps(sim, use, 16 if "batch" in kind else 1), sim)
                if compiled:
                    text += f"; {len(use)} steps, final u {sim.sim.state[0]:.4f} m/s, h {sim.sim.state[5]:.4f} m"
                lines.append(text)
                rates[("default", "transition", kind)] = rate
    for key in [k for k in rates if k[2] == "compiled"]:
        base = rates.get((key[0], key[1], "numpy"))
        if base:
            lines.append(f"speed-up compiled/numpy, {key[0]} {key[1]}: {rates[key] / base:.0f}×")
    return lines


# the floor: a bare rclpy node that answers each setpoint with a RotorTelemetry at once, taking
# it as the sim node does (its own wait set, no executor turn)
ECHO = """
import rclpy
from evtol_msgs.msg import RotorSpeedSetpoint, RotorTelemetry
from evtol_planner.ros.spin import OutsideExecutor, SubscriptionWaiter, take_queued
rclpy.init()
node = rclpy.create_node("echo")
pub = node.create_publisher(RotorTelemetry, "/sim/rotors", 100)
sub = node.create_subscription(RotorSpeedSetpoint, "/planner/rotor_setpoints", lambda m: None, 10,
                               callback_group=OutsideExecutor())
waiter = SubscriptionWaiter([sub], node.context)
try:
    while rclpy.ok():
        if waiter.wait(0.1):
            for m in take_queued(sub, 100):
                pub.publish(RotorTelemetry(lift_front_speed_rad_s=m.lift_front_rad_s))
except (Exception, KeyboardInterrupt):
    pass
"""


def latency(seconds, physics_rate_hz=RATE_HZ, publish_rate_hz=0.0, echo=False):
    import rclpy
    from rclpy.node import Node

    from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, RotorTelemetry

    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 200)))
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    ac = load_aircraft(DEFAULT_CONFIG)
    omega, _, _ = hover_trim(ac)
    exe = Path(sys.executable).parent / "evtol-sim-node"
    command = ([sys.executable, "-c", ECHO] if echo else
               [str(exe), "--ros-args", "-p", f"physics_rate_hz:={float(physics_rate_hz)}",
                "-p", f"publish_rate_hz:={float(publish_rate_hz)}", "-p", "setpoint_timeout_s:=60.0"])
    proc = subprocess.Popen(command, env=env, start_new_session=True)
    rclpy.init()
    node = Node("latency_probe")
    sent, latencies, state_arrival = {}, [], {}
    stamp = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)

    def on_state(msg):
        state_arrival[stamp(msg)] = time.perf_counter()

    def on_rotors(msg):
        # the rotors message names the setpoint it flew; the state published just before it
        # with the same stamp is the state that flew it
        key = round(msg.lift_front_speed_rad_s, 9)
        if key in sent:
            t_sent = sent.pop(key)
            t = time.perf_counter() if echo else state_arrival.get(stamp(msg))
            if t is not None and t >= t_sent:
                latencies.append((t - t_sent, t))

    pub = node.create_publisher(RotorSpeedSetpoint, "/planner/rotor_setpoints", 10)
    # the probe takes its messages from a wait set of its own (no executor turn per message):
    # the instrument adds as little as it can to what it measures
    from evtol_planner.ros.spin import OutsideExecutor, SubscriptionWaiter, take_queued
    group = OutsideExecutor()
    handlers = {node.create_subscription(AircraftState, "/sim/state", lambda m: None, 100, callback_group=group):
                on_state,        # first: a state and its rotors message that arrive together are matched
                node.create_subscription(RotorTelemetry, "/sim/rotors", lambda m: None, 100, callback_group=group):
                on_rotors}
    waiter = SubscriptionWaiter(list(handlers), node.context)

    def take(timeout_s):
        for sub in waiter.wait(timeout_s):
            for msg in take_queued(sub, 1000):
                handlers[sub](msg)
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() == 0 or node.count_publishers("/sim/rotors") == 0:
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() > deadline:
                raise RuntimeError("sim node did not come up within 60 s")
        # the first setpoint starts the flight (the sim holds hover before); let it settle for a second
        pub.publish(RotorSpeedSetpoint(lift_front_rad_s=omega, lift_rear_rad_s=omega, cruise_rad_s=60.0, plan_time_s=-1.0))
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            take(0.01)
        cpu0, wall0 = _cpu_seconds(proc.pid), time.monotonic()
        i, next_send = 0, time.monotonic()
        while time.monotonic() < wall0 + seconds:
            now = time.monotonic()
            if now >= next_send:
                i += 1
                # a distinct speed each time, both lift groups alike (no pitching), cruise rotor
                # turning: a slow forward drift from hover
                value = round(omega + 1e-6 * i, 9)
                msg = RotorSpeedSetpoint(lift_front_rad_s=value, lift_rear_rad_s=value, cruise_rad_s=60.0,
                                         plan_time_s=-1.0)
                sent[value] = time.perf_counter()
                pub.publish(msg)
                # random phase against the sim's step clock
                next_send = now + 0.05 + random.uniform(0.0, 0.005)
            take(max(0.0, min(0.005, next_send - time.monotonic())))
        cpu = (_cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - wall0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        proc.send_signal(signal.SIGINT)
        proc.wait(10)
    lat = np.array([v for v, _ in latencies]) * 1e3
    if os.environ.get("EVTOL_BENCH_DEBUG"):
        t_first = latencies[0][1]
        print([(round(v * 1e3, 1), round(t - t_first, 2)) for v, t in latencies if v > 0.006])
    if echo:
        return [f"floor (a bare rclpy echo node, the same probe): setpoint → reply latency over {len(lat)} setpoints: "
                f"p50 {np.percentile(lat, 50):.2f} ms, p90 {np.percentile(lat, 90):.2f} ms, "
                f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms"]
    publishing = "every step" if not publish_rate_hz else f"at {publish_rate_hz:.0f} Hz"
    return [f"physics {physics_rate_hz:.0f} Hz, publishing {publishing}: setpoint → /sim/state latency over "
            f"{len(lat)} setpoints ({len(sent)} never seen): p50 {np.percentile(lat, 50):.2f} ms, "
            f"p90 {np.percentile(lat, 90):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms "
            f"(target p99 ≤ 5 ms)",
            f"physics {physics_rate_hz:.0f} Hz, publishing {publishing}: sim node CPU {100 * cpu:.1f} % of a core "
            f"(target < 25 % at 200 Hz)"]


def _cpu_seconds(pid):
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--latency-seconds", type=float, default=20.0)
    ap.add_argument("--skip-latency", action="store_true")
    ap.add_argument("--latency-only", action="store_true")
    ap.add_argument("--publish-rates-hz", default="0,100,50",
                    help="telemetry rates of the latency runs, comma-separated (0 = every step)")
    args = ap.parse_args()
    lines = [] if args.latency_only else throughput()
    for line in lines:
        print(line, flush=True)
    if not args.skip_latency:
        for line in latency(args.latency_seconds, echo=True):
            print(line, flush=True)
        # every step (the baseline), the node's default telemetry rate (100 Hz) and 50 Hz
        for publish in (float(v) for v in args.publish_rates_hz.split(",")):
            for line in latency(args.latency_seconds, RATE_HZ, publish):
                print(line, flush=True)


if __name__ == "__main__":
    main()
