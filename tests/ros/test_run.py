"""ROS 2 interfaces between processes on loopback, and the end-to-end run with recording."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import GUAM_CONFIG, spin_for, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)

HERE = Path(__file__).parent


def test_interfaces_import():
    from evtol_msgs.action import PlanTransition as A
    from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, RotorTelemetry, TransitionPlan
    from evtol_msgs.srv import PlanTransition as S
    assert hasattr(RotorSpeedSetpoint(), "cruise_rad_s") and hasattr(AircraftState(), "h_m")
    assert hasattr(RotorTelemetry(), "lift_front_group_power_w") and hasattr(TransitionPlan(), "lift_front_control_points_rad_s")
    assert hasattr(S.Request(), "mass_kg") and hasattr(A.Feedback(), "constraint_violation")


@pytest.fixture(scope="module")
def ros():
    import rclpy
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    peer = subprocess.Popen([sys.executable, str(HERE / "ros_peer.py"), "60"])
    rclpy.init()
    node = rclpy.create_node("test_client")
    yield node
    node.destroy_node()
    rclpy.shutdown()
    stop(peer, timeout=10)


def test_message_round_trip_between_processes(ros):
    from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint
    got = []
    ros.create_subscription(AircraftState, "/peer/state", got.append, 10)
    pub = ros.create_publisher(RotorSpeedSetpoint, "/peer/setpoint", 10)

    def send_and_check():
        pub.publish(RotorSpeedSetpoint(lift_front_rad_s=101.5, lift_rear_rad_s=99.25, cruise_rad_s=12.0))
        return bool(got)
    assert spin_for(ros, 30, send_and_check, step_s=0.05)
    assert (got[0].u_m_s, got[0].w_m_s, got[0].theta_rad) == (101.5, 99.25, 12.0)


def test_service_and_action_between_processes(ros):
    from rclpy.action import ActionClient
    from evtol_msgs.action import PlanTransition as A
    from evtol_msgs.srv import PlanTransition as S
    cli = ros.create_client(S, "/peer/plan")
    assert cli.wait_for_service(timeout_sec=30)
    fut = cli.call_async(S.Request(final_speed_m_s=45.0))
    assert spin_for(ros, 10, fut.done, step_s=0.05)
    assert fut.result().success and fut.result().plan.energy_j == 90.0
    ac = ActionClient(ros, A, "/peer/plan_transition")
    assert ac.wait_for_server(timeout_sec=30)
    feedback = []
    gf = ac.send_goal_async(A.Goal(num_control_points=8), feedback_callback=lambda f: feedback.append(f.feedback))
    assert spin_for(ros, 10, gf.done, step_s=0.05) and gf.result().accepted
    rf = gf.result().get_result_async()
    assert spin_for(ros, 10, rf.done, step_s=0.05)
    assert rf.result().result.message == "goal 8"
    assert [f.iteration for f in feedback] == [0, 1, 2]


def test_end_to_end_run_records_everything(tmp_path):
    """planner + sim + recorder as processes: plan (default aircraft, 20 intervals), fly 3 s,
    record; the bag reads back with rosbags (independent reader) and the state evolves."""
    from evtol_planner.config import DEFAULT_CONFIG
    cmd = [str(Path(sys.executable).parent / "evtol-planner"), "run", "--config", str(DEFAULT_CONFIG),
           "--intervals", "20", "--fly-seconds", "3", "--record", str(tmp_path), "--name", "e2e"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    print(proc.stdout[-3000:], proc.stderr[-3000:])
    assert proc.returncode == 0
    assert "horizontal speed: planned" in proc.stdout
    bags = list(tmp_path.glob("*_e2e"))
    assert len(bags) == 1 and (bags[0] / "metadata.yaml").exists()
    assert not list(bags[0].glob("*.part"))
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    counts, states, plans = {}, [], []
    with AnyReader([bags[0]], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/sim/state":
                states.append(msg)
            elif conn.topic == "/planner/latest_plan":
                plans.append(msg)
    for topic in ("/planner/latest_plan", "/planner/rotor_setpoints", "/sim/state", "/sim/rotors", "/sim/odom",
                  "/planner/plan_transition/_action/feedback"):
        assert counts.get(topic, 0) > 0, topic
    rrd = list(bags[0].glob("*.rrd"))
    assert len(rrd) == 1, "the run writes its Rerun recording beside the MCAP"
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(rrd[0])],
                            capture_output=True, text=True)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert counts["/sim/state"] >= 100            # 3 s at 50 Hz
    speeds = [s.u_m_s for s in states]
    assert speeds[-1] > speeds[0] + 5.0           # the cruise rotor accelerates the aircraft
    # accuracy from the recording itself (open loop over 3 s, 20-interval plan; measured 0.006 m
    # and −0.05 %); bounds 40× and 10× the measured, for a loaded machine's timing
    h_dev, speed_error = _flown_against_plan(states, plans[-1], 3.0)
    assert h_dev < 0.2
    assert abs(speed_error) < 0.01


def _flown_against_plan(states, plan, seconds):
    """(max |flown − planned altitude|, relative speed error at the end) over the first
    ``seconds`` of plan time: the flown AircraftStates against the TransitionPlan as recorded,
    at the same plan time."""
    import numpy as np
    states = [s for s in states if s.plan_time_s >= 0]        # not the held hover before the stream
    t = np.array([s.plan_time_s for s in states])
    flown = t <= seconds + 1e-6
    assert t[flown][-1] > seconds - 0.1
    h_dev = np.array([s.h_m for s in states])[flown] - np.interp(t[flown], plan.time_s, plan.h_m)

    def horizontal(u, w, th):
        return np.asarray(u) * np.cos(th) + np.asarray(w) * np.sin(th)
    last = states[int(np.flatnonzero(flown)[-1])]
    planned_speed = np.interp(last.plan_time_s, plan.time_s, horizontal(plan.u_m_s, plan.w_m_s, plan.theta_rad))
    speed_error = horizontal(last.u_m_s, last.w_m_s, last.theta_rad) / planned_speed - 1
    print(f"flown − planned altitude: max |·| {np.abs(h_dev).max():.3f} m; final speed {100 * speed_error:+.2f} %")
    return float(np.abs(h_dev).max()), float(speed_error)


def test_guam_run_flies_the_planned_elevator_over_ros(tmp_path):
    """The GUAM aircraft (tail, elevator, unstable in pitch) planned, streamed and flown by the
    node processes at real time: the recorded setpoints carry the plan's elevator and its pitch
    θ, q with pitch_hold set; the sim's pitch augmentation flies the hold on them at its
    physics rate (sim/rotors: the plan's elevator plus its feedback), and the flight ends at
    the plan's speed and within 2 m of its altitude."""
    import json

    import numpy as np
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    guam = GUAM_CONFIG
    summary = tmp_path / "summary.json"
    cmd = [str(Path(sys.executable).parent / "evtol-planner"), "run", "--config", str(guam), "--record", str(tmp_path),
           "--name", "guam", "--summary-json", str(summary)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    print(proc.stdout[-3000:], proc.stderr[-3000:])
    assert proc.returncode == 0
    out = json.loads(summary.read_text())
    assert out["final_speed_m_s"] == pytest.approx(out["planned_final_speed_m_s"], rel=0.01)
    assert out["max_altitude_deviation_m"] < 2.0
    bag = next(tmp_path.glob("*_guam"))
    setpoints, rotors, plans, states = [], [], [], []
    topics = {"/planner/rotor_setpoints": setpoints, "/sim/rotors": rotors, "/planner/latest_plan": plans,
              "/sim/state": states}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in topics:
                topics[conn.topic].append(reader.deserialize(raw, conn.msgtype))
    plan = plans[-1]
    assert len(plan.elevator_control_points_rad) == 8 and len(plan.elevator_rad) == len(plan.time_s)
    t = np.array([s.plan_time_s for s in setpoints])
    sent = np.array([s.elevator_rad for s in setpoints])
    inside = (t >= 0) & (t <= plan.duration_s)
    planned = np.interp(t[inside], plan.time_s, plan.elevator_rad)
    assert np.ptp(sent[inside]) > 0.5                                  # the elevator is used (±30°)
    assert np.abs(sent[inside] - planned).max() < 0.02                # the plan's (its samples interpolated)
    assert all(s.pitch_hold for s, flown_here in zip(setpoints, inside) if flown_here)
    for field, column in (("pitch_ref_rad", "theta_rad"), ("pitch_rate_ref_rad_s", "q_rad_s")):
        ref = np.array([getattr(s, field) for s in setpoints])[inside]
        assert np.abs(ref - np.interp(t[inside], plan.time_s, getattr(plan, column))).max() < 0.01, field
    # the sim flies the plan's elevator plus its hold's feedback (a state and the rotors of one
    # step share their stamp, so the state gives the rotors' plan time)
    stamp = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
    plan_time = {stamp(m): m.plan_time_s for m in states}
    flown = np.array([(plan_time[stamp(r)], r.elevator_rad) for r in rotors
                      if 0 <= plan_time.get(stamp(r), -1.0) <= plan.duration_s])
    assert len(flown) > 100 and np.ptp(flown[:, 1]) > 0.5 and np.abs(flown[:, 1]).max() <= 0.5236 + 1e-9
    feedback = np.abs(flown[:, 1] - np.interp(flown[:, 0], plan.time_s, plan.elevator_rad))
    print(f"pitch hold feedback: median {np.median(feedback):.4f} rad, largest {feedback.max():.4f} rad")
    assert 0 < np.median(feedback) < 0.01 and feedback.max() < 0.3


def test_two_aircraft_in_one_domain_fly_their_own_plans(tmp_path):
    """Two runs in one ROS domain at once, each under its own namespace, /ac1 planned to 40 m/s
    and /ac2 to 45 m/s, each flying 3 s open loop: each sim follows its own plan (as recorded in
    its own bag) as closely as one aircraft alone does, each bag holds only its aircraft's
    topics, and the shared /diagnostics shows both sims in the same graph. The second run starts
    1.5 s after the first, so the two streams' plan times differ by about that much at any
    instant: a sim that took the other's setpoints too would see its stream's plan time jump
    back and forth and re-anchor (evtol_planner.sim.simulator.SetpointSchedule), and the plan time its
    states report would go backwards (once is the planner's own logged restart of a stream the
    sim anchored late, at the stream's start)."""
    import numpy as np
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    procs = {}
    for ns, speed in (("/ac1", 40.0), ("/ac2", 45.0)):
        # half real time and 100 Hz physics: the other aircraft's start-up and solve share the
        # 2-core machine with this one's flight (at full rate a starved sim fell 30 % behind)
        cmd = [str(Path(sys.executable).parent / "evtol-planner"), "run", "--namespace", ns, "--intervals", "20",
               "--final-speed-m-s", str(speed), "--fly-seconds", "3", "--real-time-factor", "0.5",
               "--physics-rate-hz", "100", "--record", str(tmp_path), "--name", ns[1:]]
        procs[ns] = subprocess.Popen(cmd, stdout=open(tmp_path / f"{ns[1:]}.log", "w"), stderr=subprocess.STDOUT)
        time.sleep(1.5)
    # each sim's clock is in its aircraft's namespace (run remaps /clock), none on the root /clock
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    context = rclpy.Context()           # a context of its own: this module's fixture may hold the default
    context.init()
    listener = rclpy.create_node("clock_listener", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    clocks = {name: [] for name in ("/ac1/clock", "/ac2/clock", "/clock")}
    for name in clocks:
        listener.create_subscription(Clock, name, clocks[name].append, 10)
    end = time.monotonic() + 600
    while time.monotonic() < end and any(p.poll() is None for p in procs.values()):
        executor.spin_once(timeout_sec=0.05)
    listener.destroy_node()
    context.shutdown()
    assert clocks["/ac1/clock"] and clocks["/ac2/clock"] and not clocks["/clock"], {k: len(v) for k, v in clocks.items()}
    for ns, proc in procs.items():
        proc.wait(timeout=60)
        print(ns, (tmp_path / f"{ns[1:]}.log").read_text()[-2500:])
        assert proc.returncode == 0, ns
    statuses = set()
    for ns, speed in (("/ac1", 40.0), ("/ac2", 45.0)):
        bag = next(tmp_path.glob(f"*_{ns[1:]}"))
        states, plans = [], []
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            topics = {c.topic for c in reader.connections}
            for conn, _, raw in reader.messages():
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic == "/diagnostics":
                    statuses |= {s.name for s in msg.status}
                elif conn.topic == f"{ns}/sim/state":
                    states.append(msg)
                elif conn.topic == f"{ns}/planner/latest_plan":
                    plans.append(msg)
        assert topics - {"/diagnostics"} and all(t.startswith(ns + "/") for t in topics - {"/diagnostics"}), topics
        assert plans and plans[-1].final_speed_m_s == pytest.approx(speed, rel=1e-3)
        states = [s for s in states if s.plan_time_s >= 0]
        flown_times = np.array([s.plan_time_s for s in states])
        back = np.flatnonzero(np.diff(flown_times) <= 0)
        if back.size:
            # the one step back a stream may take: the planner's own restart, at the stream's
            # first states, of a stream the sim anchored late (node.LATE_ANCHOR_S; DDS matched
            # the sim's side late), and said so
            log = (tmp_path / f"{ns[1:]}.log").read_text()
            assert back.size == 1 and back[0] < 10 and "streaming again from plan time 0" in log, (ns, back)
            states, flown_times = states[back[0] + 1:], flown_times[back[0] + 1:]
        assert len(flown_times) > 100 and np.all(np.diff(flown_times) > 0), ns      # one stream, never re-anchored
        h_dev, speed_error = _flown_against_plan(states, plans[-1], 3.0)
        assert h_dev < 0.2 and abs(speed_error) < 0.01, ns           # as the one-aircraft run's bounds
        from evtol_planner.telemetry.rerun_export import collect
        plan, _, flown, rotors = collect(bag)              # the Rerun export finds them under NS
        assert plan is not None and len(flown) > 100 and len(rotors) > 100
        assert list(bag.glob("*.rrd"))
    assert {"ac1/sim: timing", "ac2/sim: timing", "ac1/planner: solver", "ac2/planner: solver"} <= statuses, statuses
