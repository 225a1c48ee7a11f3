"""The sim node under bad setpoints, a stopped stream and a burst: real processes on
loopback (sim node, recorder), a plain rclpy peer here."""
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from helpers import GUAM_CONFIG, BIN, spin_for as _spin_for, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


@pytest.fixture()
def peer(tmp_path, request):
    """A sim node process (200 Hz, setpoint timeout 0.5 s; more ``--ros-args`` by indirect
    parametrization) and a peer node subscribed to what it says."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, RotorTelemetry

    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    log = open(tmp_path / "sim.log", "w")
    extra = list(getattr(request, "param", []))
    sim = subprocess.Popen([str(BIN / "evtol-sim-node"), "--ros-args", "-p", "setpoint_timeout_s:=0.5", *extra],
                           stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node("sim_peer")
    got = {"diag": [], "state": [], "rotors": []}
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diag"].append((time.monotonic(), m)), 100)
    node.create_subscription(AircraftState, "/sim/state", lambda m: got["state"].append(m), 1000)
    node.create_subscription(RotorTelemetry, "/sim/rotors", lambda m: got["rotors"].append(m), 1000)
    # a history as deep as the burst: the writer never blocks and never drops before delivery
    pub = node.create_publisher(RotorSpeedSetpoint, "/planner/rotor_setpoints",
                                QoSProfile(depth=10_001, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE))
    assert _spin_for(node, 60, lambda: pub.get_subscription_count() > 0), "sim node did not come up"
    yield node, pub, got, sim, tmp_path
    node.destroy_node()
    rclpy.try_shutdown()
    stop(sim, signal.SIGINT)
    log.close()
    assert sim.returncode == 0, (tmp_path / "sim.log").read_text()[-2000:]


def _messages(got, since=0.0):
    level = lambda v: v[0] if isinstance(v, bytes) else int(v)      # a byte field in rclpy
    return [(t, level(st.level), st.message, {kv.key: kv.value for kv in st.values})
            for t, m in got["diag"] if t >= since for st in m.status]


def _hover(value=100.0):
    from evtol_msgs.msg import RotorSpeedSetpoint
    return RotorSpeedSetpoint(lift_front_rad_s=value, lift_rear_rad_s=value, cruise_rad_s=50.0, plan_time_s=-1.0)


def test_the_node_logs_its_domain_and_discovery_range(peer):
    """docs/ros.md: a node says at start who can reach it."""
    _, _, _, _, tmp_path = peer
    line = f"ROS domain {os.environ['ROS_DOMAIN_ID']}, discovery range LOCALHOST"
    end = time.monotonic() + 10                 # logged once the node is built, after it subscribed
    while time.monotonic() < end and line not in (tmp_path / "sim.log").read_text():
        time.sleep(0.05)
    assert line in (tmp_path / "sim.log").read_text(), (tmp_path / "sim.log").read_text()[-2000:]


def test_parameters_read_at_start_are_read_only(peer):
    """A change of a parameter the sim reads only at start (its physics rate) is refused with a
    reason, not silently ignored; the value stays as it was."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    node, _, _, _, _ = peer
    client = AsyncParameterClient(node, "sim")
    assert client.wait_for_services(timeout_sec=10)
    future = client.set_parameters([Parameter("physics_rate_hz", Parameter.Type.DOUBLE, 100.0)])
    assert _spin_for(node, 10, future.done)
    result = future.result().results[0]
    assert not result.successful and "read-only" in result.reason.lower().replace("read only", "read-only")
    got = client.get_parameters(["physics_rate_hz"])
    assert _spin_for(node, 10, got.done)
    assert got.result().values[0].double_value == 200.0


def test_bad_setpoints_are_rejected_reported_and_never_flown(peer):
    node, pub, got, sim, _ = peer
    pub.publish(_hover())
    assert _spin_for(node, 10, lambda: len(got["rotors"]) > 20)
    bad = [("lift_front_rad_s", math.nan), ("lift_rear_rad_s", math.inf), ("cruise_rad_s", -1.0),
           ("lift_front_rad_s", 1e6), ("plan_time_s", math.nan), ("elevator_rad", 0.1)]   # no tail: only 0
    for field, value in bad:
        msg = _hover()
        setattr(msg, field, value)
        pub.publish(msg)
    errors = lambda: [m for _, level, m, _ in _messages(got) if level == 2 and "setpoint rejected" in m]
    assert _spin_for(node, 10, lambda: len(errors()) == len(bad)), _messages(got)
    for (field, _), text in zip(bad, errors()):
        assert f"field '{field}'" in text
        if field == "elevator_rad":
            assert "allowed range [-0.0, 0.0]" in text and "has no tail" in text
        elif field != "plan_time_s":
            assert "allowed range [0, " in text
    n = len(got["rotors"])
    assert _spin_for(node, 5, lambda: len(got["rotors"]) > n + 100)      # still flying
    recent = got["rotors"][-50:]
    assert all(r.lift_front_speed_rad_s == 100.0 and r.cruise_speed_rad_s == 50.0 and r.elevator_rad == 0.0
               for r in recent)
    assert all(math.isfinite(s.u_m_s) and math.isfinite(s.h_m) for s in got["state"])
    assert sim.poll() is None


GUAM = GUAM_CONFIG


@pytest.mark.parametrize("peer", [["-p", f"config:={GUAM}"]], indirect=True)
def test_elevator_setpoints_are_flown_reported_and_range_checked(peer):
    """With a tail the sim flies the setpoint's elevator and reports it on sim/rotors; one
    beyond ±30° is rejected, naming the field and its range, and the last good one is held."""
    node, pub, got, sim, _ = peer
    msg = _hover()
    msg.elevator_rad = 0.2
    pub.publish(msg)
    assert _spin_for(node, 10, lambda: len(got["rotors"]) > 20 and got["rotors"][-1].elevator_rad == 0.2)
    msg = _hover()
    msg.elevator_rad = 0.7
    pub.publish(msg)
    errors = lambda: [m for _, level, m, _ in _messages(got) if level == 2 and "setpoint rejected" in m]
    assert _spin_for(node, 10, lambda: len(errors()) == 1), _messages(got)
    assert "field 'elevator_rad' = 0.7 is outside the allowed range [-0.5236, 0.5236]" in errors()[0]
    n = len(got["rotors"])
    assert _spin_for(node, 5, lambda: len(got["rotors"]) > n + 50)
    assert all(r.elevator_rad == 0.2 for r in got["rotors"][-50:])
    # a pitch reference beyond its range is rejected the same way, and a good one is taken
    msg = _hover()
    msg.elevator_rad, msg.pitch_hold, msg.pitch_ref_rad = 0.2, True, 2.0
    pub.publish(msg)
    assert _spin_for(node, 10, lambda: any("field 'pitch_ref_rad' = 2.0 is outside the allowed range "
                                           "[-1.5708, 1.5708]" in m for m in errors())), _messages(got)
    msg.pitch_ref_rad = 0.1
    pub.publish(msg)
    n = len(got["rotors"])
    assert _spin_for(node, 5, lambda: len(got["rotors"]) > n + 50)
    assert not any("= 0.1 " in m for m in errors()) and sim.poll() is None


def test_setpoint_stream_stop_is_reported_held_and_resumed(peer):
    """The README's claim: with setpoint_timeout_s = 0.5 the WARN arrives 0.5–0.7 s after the
    last setpoint (the sim checks at its diagnostics rate), the sim holds the last speeds and
    says so when the stream resumes."""
    node, pub, got, sim, _ = peer
    for _ in range(50):                                 # 1 s of setpoints at 50 Hz
        pub.publish(_hover(101.0))
        stopped = time.monotonic()                      # the last one's publish time
        _spin_for(node, 0.02)
    timeout = lambda: [(t, m) for t, level, m, _ in _messages(got, stopped) if level == 1 and "setpoint timeout" in m]
    assert _spin_for(node, 3, lambda: bool(timeout())), _messages(got, stopped)
    delay = timeout()[0][0] - stopped
    print(f"timeout WARN {delay:.3f} s after the last setpoint")
    assert 0.5 <= delay <= 0.7
    n = len(got["rotors"])
    assert _spin_for(node, 1.0, lambda: len(got["rotors"]) > n + 35)    # holds, keeps integrating (50 Hz telemetry)
    assert all(r.lift_front_speed_rad_s == 101.0 for r in got["rotors"][-50:])
    resumed_at = time.monotonic()
    pub.publish(_hover(102.0))
    resumed = lambda: [m for t, level, m, _ in _messages(got, resumed_at) if level == 0 and m == "setpoints resumed"]
    assert _spin_for(node, 3, lambda: bool(resumed()))
    assert _spin_for(node, 2, lambda: got["rotors"][-1].lift_front_speed_rad_s == 102.0)


def test_setpoints_are_flown_at_their_plan_times_not_on_arrival(peer):
    """A whole second of setpoints with real plan times (a lift-speed ramp 100 + 20·t rad/s at
    100 Hz), published at once: the sim flies them at their plan times behind its 50 ms jitter
    buffer, interpolating between samples. Read from /sim/rotors against the sim time of the
    /sim/state published with it: the speed ramps at 20 rad/s per sim second (on arrival it
    would jump to the last sample, 119.8 rad/s), from 100 rad/s at the plan's start."""
    from evtol_msgs.msg import RotorSpeedSetpoint
    node, pub, got, sim, _ = peer
    start_index = len(got["state"])
    for k in range(100):
        t = k / 100
        pub.publish(RotorSpeedSetpoint(lift_front_rad_s=100.0 + 20.0 * t, lift_rear_rad_s=100.0, cruise_rad_s=50.0,
                                       plan_time_s=t))
    assert _spin_for(node, 10, lambda: any(s.plan_time_s > 1.2 for s in got["state"][start_index:]))   # past the ramp
    stamp = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)
    time_of = {stamp(s): s.time_s for s in got["state"][start_index:] if s.plan_time_s >= 0}   # flown, not held
    pairs = np.array([(time_of[stamp(r)], r.lift_front_speed_rad_s) for r in got["rotors"]
                      if stamp(r) in time_of])
    ramp = pairs[(pairs[:, 1] > 100.5) & (pairs[:, 1] < 119.0)]
    slope, offset = np.polyfit(ramp[:, 0], ramp[:, 1], 1)
    start = (100.0 - offset) / slope                     # sim time at which the plan started
    print(f"ramp: {len(ramp)} samples, slope {slope:.3f} rad/s², plan start at sim time {start:.3f} s")
    assert slope == pytest.approx(20.0, rel=0.02)
    assert np.abs(ramp[:, 1] - (offset + slope * ramp[:, 0])).max() < 0.05        # linear in between
    assert ramp[:, 0].max() - ramp[:, 0].min() > 0.8                            # flown over ~1 s of sim time
    assert pairs[np.argmin(pairs[:, 0]), 1] < 100.5                         # from the ramp's start
    assert abs(start - pairs[:, 0].min()) < 0.06


def test_burst_of_setpoints_all_taken_and_recorded(peer):
    """A burst of 10^4 on-arrival setpoints as fast as this process can publish: the sim
    accepts every one and keeps its step budget (sim time keeps up with the wall clock, the
    average step within budget); the recorder loses none (counts read back by rosbags, an
    independent reader). Both drain their queues in one executor turn (ros/spin.py take_queued).
    The wait for the last one lasts as long as the count still rises: the intake rate is the
    machine's (benchmarks, not this test), losing or rejecting a setpoint is the defect."""
    from evtol_planner.ros.names import RECORDER_NODE
    node, pub, got, sim, tmp = peer
    folder = tmp / "burst"
    recorder = subprocess.Popen([str(BIN / "evtol-recorder"), str(folder), "burst"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert _spin_for(node, 60, lambda: any(i.node_name == RECORDER_NODE for i in
                                               node.get_subscriptions_info_by_topic("/planner/rotor_setpoints")))
        _spin_for(node, 0.5)
        pub.publish(_hover())
        _spin_for(node, 1.0)
        start_state = got["state"][-1]
        wall0 = time.monotonic()
        burst = 10_000
        msg = _hover()
        from rclpy._rclpy_pybind11 import RCLError
        blocked = 0
        for i in range(burst):
            msg.lift_front_rad_s = msg.lift_rear_rad_s = 100.0 + 1e-6 * (i % 1000)
            while True:
                try:
                    pub.publish(msg)
                    break
                except RCLError:        # KEEP_ALL history full: the readers are behind, wait
                    blocked += 1
                    _spin_for(node, 0.001)
        publish_s = time.monotonic() - wall0

        def accepted():
            values = [v for _, _, m, v in _messages(got) if m.startswith("timing")]
            return int(values[-1]["setpoints_accepted"]) if values else 0
        count = accepted()
        while count < burst + 1:                        # until the count stops rising for 10 s
            if not _spin_for(node, 10, lambda: accepted() > count):
                break
            count = accepted()
        assert accepted() >= burst + 1, accepted()
        _spin_for(node, 1.5)                            # one more timing report after the burst
        wall = time.monotonic() - wall0
        timing = [v for t, _, m, v in _messages(got, wall0) if m.startswith("timing")]
        end_state = got["state"][-1]
        sim_advance = end_state.time_s - start_state.time_s
        print(f"burst published in {publish_s:.1f} s ({blocked} publish calls waited on full queues); sim advanced {sim_advance:.2f} s in {wall:.2f} s of wall; "
              f"timing reports {timing[-1]}")
        assert accepted() == burst + 1
        assert int(timing[-1]["setpoints_rejected"]) == 0
        # a tick that ran > 50 ms re-anchors (an "overrun"). With this process's publisher busy
        # on one of the two cores and the recorder on the other, the OS now and then holds the
        # sim off for that long: from 1 to 36 in 32 s in runs of the same code (the count
        # follows the machine's load). An executor blocked by the sim's own
        # work would overrun on every tick, ~20 per second: the bound separates the two.
        assert int(timing[-1]["overruns"]) <= 2 * wall
        assert float(timing[-1]["step_cost_s"]) < float(timing[-1]["step_budget_s"])
        assert abs(sim_advance - wall) < 0.1 * wall + 0.2
    finally:
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, out
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/planner/rotor_setpoints"] == burst + 1


@pytest.mark.parametrize("peer, word", [(["-p", "real_time_factor:=4.0"], "lags"),
                                        (["-p", "real_time_factor:=0.25"], "leads")], indirect=["peer"])
def test_a_stream_off_the_sims_clock_is_reported_naming_both_rates(peer, word):
    """A stream timed for real time (plan time = wall time since its start, 50 Hz) into a sim at
    4× falls behind the sim's clock, and into one at 0.25× runs ahead of it: both are WARNed on
    `sim: stream` with the two rates, and never silently flown."""
    from evtol_msgs.msg import RotorSpeedSetpoint
    node, pub, got, sim, _ = peer
    start = time.monotonic()
    while time.monotonic() - start < 6.0:
        pub.publish(RotorSpeedSetpoint(lift_front_rad_s=100.0, lift_rear_rad_s=100.0, cruise_rad_s=50.0,
                                       plan_time_s=time.monotonic() - start))
        _spin_for(node, 0.02)
    _spin_for(node, 1.2)
    stream = [(st.level, st.message) for _, m in got["diag"] for st in m.status if st.name == "sim: stream"]
    warned = [text for level, text in stream if level == b"\x01" or level == 1]
    print(warned[0] if warned else stream)
    assert warned and all(f"setpoint stream {word} the sim's clock" in text for text in warned)
    rtf = 4.0 if word == "lags" else 0.25
    assert any("the stream runs at 1.0" in text or "the stream runs at 0.9" in text for text in warned)
    assert all(f"real_time_factor {rtf:g})" in text for text in warned)


def test_each_task_has_its_own_status_republished_every_second(peer):
    """/diagnostics carries one status per task, `sim: setpoints`, `sim: timing`, `sim: stream`,
    each every second with its current level: after a stopped stream the setpoints task stays
    WARN in every report while the timing task beside it is OK (one name for both would let the
    OK mask the WARN)."""
    node, pub, got, sim, _ = peer
    for _ in range(10):
        pub.publish(_hover(101.0))
        _spin_for(node, 0.02)
    stopped = time.monotonic()
    _spin_for(node, 3.5)
    reports = [{st.name: st for st in m.status} for t, m in got["diag"] if t > stopped + 0.8 and len(m.status) > 1]
    assert len(reports) >= 2, [len(m.status) for _, m in got["diag"]]
    level = lambda v: v[0] if isinstance(v, bytes) else int(v)
    for report in reports:
        assert {"sim: setpoints", "sim: timing", "sim: stream"} <= set(report)
        assert level(report["sim: setpoints"].level) == 1 and "setpoint timeout" in report["sim: setpoints"].message
        assert level(report["sim: timing"].level) == 0, [(v.key, v.value) for v in report["sim: timing"].values]
    times = [t for t, m in got["diag"] if t > stopped + 0.8 and len(m.status) > 1]
    assert all(0.8 < b - a < 1.2 for a, b in zip(times, times[1:]))


def test_a_bad_edgewise_inflow_ends_the_start_naming_the_parameter_and_its_choices():
    """``edgewise_inflow`` is read at start: a value other than dynamic or quasi_steady ends the
    node with one line naming the parameter and the choices, no traceback."""
    out = subprocess.run([str(BIN / "evtol-sim-node"), "--ros-args", "-p", "edgewise_inflow:=pitt"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert "'edgewise_inflow'" in text and "dynamic" in text and "quasi_steady" in text, text
    assert "Traceback" not in text, text
