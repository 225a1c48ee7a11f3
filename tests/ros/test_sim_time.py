"""The sim owns simulation time: its /clock, a live sim that holds hover before any
stream, and a planner and a sim started by hand that fly a plan at any real_time_factor of the
sim, with and without use_sim_time. Real processes on loopback DDS, a plain rclpy peer here."""
import signal
import subprocess
import time

import numpy as np
import pytest

from helpers import BIN, spin_for as _spin_for, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


class Peer:
    """An rclpy node that hears the sim's state, rotors and clock, the latched plan and
    /diagnostics (each with its wall arrival time)."""

    def __init__(self, name="sim_time_peer"):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from evtol_msgs.msg import AircraftState, RotorTelemetry, TransitionPlan
        rclpy.init()
        self.node = rclpy.create_node(name)
        self.got = {"state": [], "rotors": [], "clock": [], "plan": [], "diag": []}
        add = lambda key: (lambda m: self.got[key].append((time.monotonic(), m)))
        self.node.create_subscription(AircraftState, "/sim/state", add("state"), 1000)
        self.node.create_subscription(RotorTelemetry, "/sim/rotors", add("rotors"), 1000)
        self.node.create_subscription(Clock, "/clock", add("clock"), 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", add("diag"), 100)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(TransitionPlan, "/planner/latest_plan", add("plan"), latched)

    def spin_for(self, seconds, cond=lambda: False):
        return _spin_for(self.node, seconds, cond)

    def statuses(self, since=0.0):
        level = lambda v: v[0] if isinstance(v, bytes) else int(v)
        return [(t, st.name, level(st.level), st.message, {kv.key: kv.value for kv in st.values})
                for t, m in self.got["diag"] if t >= since for st in m.status]

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()


def _start(args, log):
    return subprocess.Popen([str(a) for a in args], stdout=log, stderr=subprocess.STDOUT)


@pytest.fixture()
def procs(tmp_path):
    started = []

    def start(name, args):
        log = open(tmp_path / f"{name}.log", "w")
        started.append((name, _start(args, log), log))
        return started[-1][1]
    yield start
    for name, proc, log in started:
        stop(proc, signal.SIGINT)
        log.close()
        # the node's own log in the report of a failed test (pytest shows teardown output then)
        print(f"--- {name}.log (last 3000 characters) ---\n{(tmp_path / f'{name}.log').read_text()[-3000:]}")
        assert proc.returncode == 0, (name, (tmp_path / f"{name}.log").read_text()[-2000:])


def test_a_live_sim_holds_hover_trim_on_its_own_clock_and_reset_returns_to_it(procs):
    """From its start, before any setpoint, the sim publishes state and rotors at its telemetry
    rate (50 Hz of sim time here) and /clock at its real_time_factor (2): the aircraft held at the
    configured altitude and speed, the lift rotors at hover trim (103.8 rad/s for the default
    aircraft, test_bem.py), plan time −1 and flight time 0. A stream then flies (flight time
    runs with the clock); sim/reset brings back the held hover at trim."""
    from std_srvs.srv import Trigger

    from evtol_msgs.msg import RotorSpeedSetpoint
    from evtol_planner.config import load_aircraft
    from evtol_planner.model.aircraft import hover_trim
    aircraft = load_aircraft()
    omega_trim = hover_trim(aircraft)[0]
    wall0 = time.monotonic()
    procs("sim", [BIN / "evtol-sim-node", "--ros-args", "-p", "real_time_factor:=2.0", "-p", "publish_rate_hz:=50.0"])
    peer = Peer()
    try:
        assert peer.spin_for(60, lambda: len(peer.got["state"]) > 0), "no state from an idle sim"
        print(f"first state {peer.got['state'][0][0] - wall0:.2f} s after start")
        n0 = len(peer.got["state"])
        t0 = time.monotonic()
        peer.spin_for(2.0)
        held = [m for _, m in peer.got["state"][n0:]]
        rate = len(held) / (time.monotonic() - t0)
        assert 90 < rate < 110, rate                 # its telemetry rate: 50 per sim second, 100 per wall second
        assert all(m.plan_time_s == -1.0 and m.time_s == 0.0 and m.energy_j == 0.0 for m in held)
        assert all(m.h_m == aircraft.mission.altitude_m and m.u_m_s == aircraft.mission.initial_speed_m_s
                   and m.w_m_s == 0.0 and m.theta_rad == 0.0 for m in held)
        rotors = [m for _, m in peer.got["rotors"][-20:]]
        assert all(r.lift_front_speed_rad_s == pytest.approx(omega_trim, rel=1e-9) and r.cruise_speed_rad_s == 0.0
                   for r in rotors)
        # trim: the 8 lift rotors carry the weight
        weight = aircraft.mass_kg * aircraft.gravity_m_s2
        assert 2 * aircraft.lift_rotors_per_group * rotors[-1].lift_front_thrust_n == pytest.approx(weight, rel=1e-6)
        clock = np.array([(w, m.clock.sec + 1e-9 * m.clock.nanosec) for w, m in peer.got["clock"]])
        recent = clock[clock[:, 0] > clock[-1, 0] - 1.5]
        clock_rate = np.polyfit(recent[:, 0], recent[:, 1], 1)[0]
        print(f"held: {rate:.1f} states/s, clock {clock_rate:.3f} sim s per wall s")
        assert clock_rate == pytest.approx(2.0, rel=0.05)
        assert np.all(np.diff(clock[:, 1]) >= 0)

        pub = peer.node.create_publisher(RotorSpeedSetpoint, "/planner/rotor_setpoints", 10)
        assert peer.spin_for(10, lambda: pub.get_subscription_count() > 0)
        n1 = len(peer.got["state"])
        pub.publish(RotorSpeedSetpoint(lift_front_rad_s=110.0, lift_rear_rad_s=110.0, cruise_rad_s=0.0, plan_time_s=-1.0))
        peer.spin_for(1.0)
        flying = [m for _, m in peer.got["state"][n1:] if m.time_s > 0]
        assert flying and flying[-1].time_s > 1.5 and flying[-1].h_m > aircraft.mission.altitude_m + 0.1  # climbs

        reset = peer.node.create_client(Trigger, "/sim/reset")
        assert reset.wait_for_service(timeout_sec=10)
        future = reset.call_async(Trigger.Request())
        assert peer.spin_for(10, future.done) and future.result().success
        n2 = len(peer.got["state"])
        peer.spin_for(0.5)
        after = [m for _, m in peer.got["state"][n2 + 2:]]
        assert after and all(m.time_s == 0.0 and m.plan_time_s == -1.0 and m.h_m == aircraft.mission.altitude_m
                             for m in after)
        assert peer.got["rotors"][-1][1].lift_front_speed_rad_s == pytest.approx(omega_trim, rel=1e-9)
        clock_after = peer.got["clock"][-1][1].clock
        assert clock_after.sec + 1e-9 * clock_after.nanosec > clock[-1, 1]        # the clock never goes back
    finally:
        peer.close()


def _fly_by_hand(procs, sim_args, planner_args, wall_limit_s, plan_seconds=None):
    """A sim and a planner started by hand (their defaults but ``*_args``), an action goal with
    execute; → (plan, flown states) once the sim reported ``plan_seconds`` of the plan (all of
    it by default)."""
    from rclpy.action import ActionClient

    from evtol_msgs.action import PlanTransition
    procs("sim", [BIN / "evtol-sim-node", "--ros-args", *sim_args])
    procs("planner", [BIN / "evtol-planner-node", "--ros-args", *planner_args])
    peer = Peer()
    try:
        client = ActionClient(peer.node, PlanTransition, "/planner/plan_transition")
        assert client.wait_for_server(timeout_sec=120), "planner did not come up"
        assert peer.spin_for(60, lambda: len(peer.got["state"]) > 5), "no state from the sim"
        future = client.send_goal_async(PlanTransition.Goal(execute=True))
        assert peer.spin_for(60, lambda: future.done() and peer.got["plan"]), "no plan"
        plan = peer.got["plan"][-1][1]
        end = plan.duration_s if plan_seconds is None else plan_seconds
        flown_to = lambda: max([m.plan_time_s for _, m in peer.got["state"]] + [-1.0])
        assert peer.spin_for(wall_limit_s, lambda: flown_to() >= end), flown_to()
        return plan, [m for _, m in peer.got["state"] if 0.0 <= m.plan_time_s <= end + 1e-6], peer.statuses()
    finally:
        peer.close()


def _against_plan(plan, states):
    """(max |flown − planned altitude| [m], final horizontal-speed error [relative])."""
    t = np.array([m.plan_time_s for m in states])
    h = np.array([m.h_m for m in states]) - np.interp(t, plan.time_s, plan.h_m)
    horizontal = lambda u, w, th: np.asarray(u) * np.cos(th) + np.asarray(w) * np.sin(th)
    last = states[-1]
    planned = np.interp(last.plan_time_s, plan.time_s, horizontal(plan.u_m_s, plan.w_m_s, plan.theta_rad))
    error = horizontal(last.u_m_s, last.w_m_s, last.theta_rad) / planned - 1
    print(f"{len(states)} states to {last.plan_time_s:.2f} s: altitude off the plan by at most "
          f"{np.abs(h).max():.3f} m, final speed {100 * error:+.3f} %")
    return float(np.abs(h).max()), float(error)


@pytest.mark.parametrize("rtf, plan_seconds", [(4.0, None), (0.25, 3.0), (20.0, None)])
def test_hand_started_nodes_fly_the_plan_at_the_sims_real_time_factor(procs, rtf, plan_seconds):
    """`evtol-sim-node --ros-args -p real_time_factor:=RTF` and `evtol-planner-node` at its
    defaults: the stream follows the sim's clock, and the flight follows the plan within 1 m
    and 1 % of its speed, over the whole plan at 4× and 20×, over its first 3 s at 0.25× (12 s
    of wall time). No stream lag or lead is reported."""
    plan, states, statuses = _fly_by_hand(procs, ["-p", f"real_time_factor:={rtf}"], [],
                                          wall_limit_s=60 + 20 / rtf, plan_seconds=plan_seconds)
    h_dev, error = _against_plan(plan, states)
    assert h_dev < 1.0 and abs(error) < 0.01
    stream = [(level, message) for _, name, level, message, _ in statuses if name == "sim: stream"]
    assert stream and all(level == 0 for level, _ in stream), stream


def test_with_use_sim_time_every_node_runs_on_the_sims_clock(procs):
    """use_sim_time:=true on the sim and the planner, the sim at 3× real time: the plan is flown
    as above, and the stamps of states and of the plan are simulation time (the clock starts
    at 0 with the sim, so they are seconds, not the wall clock's 1.7e9)."""
    plan, states, _ = _fly_by_hand(procs, ["-p", "real_time_factor:=3.0", "-p", "use_sim_time:=true"],
                                   ["-p", "use_sim_time:=true"], wall_limit_s=90)
    h_dev, error = _against_plan(plan, states)
    assert h_dev < 1.0 and abs(error) < 0.01
    stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
    assert 0.0 < stamp(plan) < 600.0
    stamps = np.array([stamp(m) for m in states])
    assert 0.0 < stamps[0] < 600.0 and np.all(np.diff(stamps) >= 0)
    # the stamps advance with flight time (3× the wall), apart from the jitter of /clock's delivery
    assert stamps[-1] - stamps[0] == pytest.approx(states[-1].time_s - states[0].time_s, abs=0.5)


def test_a_plan_executed_before_a_sim_listens_streams_from_its_start(procs):
    """A planner asked to execute before any sim subscribed to its setpoints (here: no sim at
    all for 3 s) holds the stream and says so on /diagnostics; the sim started then flies the
    plan from plan time 0, not from where a stream started earlier would be (the sim anchors
    the plan on the first setpoint it receives)."""
    from rclpy.action import ActionClient

    from evtol_msgs.action import PlanTransition
    procs("planner", [BIN / "evtol-planner-node", "--ros-args"])
    peer = Peer()
    try:
        client = ActionClient(peer.node, PlanTransition, "/planner/plan_transition")
        assert client.wait_for_server(timeout_sec=120), "planner did not come up"
        future = client.send_goal_async(PlanTransition.Goal(execute=True))
        assert peer.spin_for(60, lambda: future.done() and peer.got["plan"]), "no plan"
        peer.spin_for(3.0)
        waiting = [m for _, name, level, m, _ in peer.statuses() if name == "planner: execution" and level == 1]
        assert any("waiting for a sim" in m for m in waiting), peer.statuses()[-5:]
        procs("sim", [BIN / "evtol-sim-node", "--ros-args"])
        flown_to = lambda: max([m.plan_time_s for _, m in peer.got["state"]] + [-1.0])
        assert peer.spin_for(120, lambda: flown_to() >= 2.0), flown_to()
        # the sim anchors the plan on the first setpoint it receives: plan time = flight time +
        # that setpoint's plan time (measured 0–0.14 s: the first few can be lost while DDS
        # completes the match on the sim's side; a stream sent before the sim listened: 3 s and
        # more; past 0.25 s the planner streams again from plan time 0)
        first = next(m for _, m in peer.got["state"] if m.plan_time_s >= 0)
        assert abs(first.plan_time_s - first.time_s) < 1.0, (first.plan_time_s, first.time_s)
        plan = peer.got["plan"][-1][1]
        h_dev, _ = _against_plan(plan, [m for _, m in peer.got["state"] if 0 <= m.plan_time_s <= 2.0])
        assert h_dev < 0.2
    finally:
        peer.close()
