"""The closed loop over ROS on real processes: `evtol-planner run --closed-loop` under a gust
against open loop, a closed-loop goal cancelled and with re-plans failing mid-flight, bad input
refused naming the field while the nodes keep serving."""
import json
import os
import re
import subprocess

import numpy as np
import pytest

from helpers import BIN, spin_for, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


@pytest.mark.parametrize("argv, name", [(["--turbulence", "moderate"], "seed"), (["--wind-m-s", "nan,0"], "wind_x_m_s"),
                                        (["--wind-m-s", "3"], "wind_m_s"), (["--mass-factor", "9"], "mass_factor"),
                                        (["--gust-m-s", "3", "--gust-length-s", "-1"], "gust_length_s"),
                                        (["--namespace", "ac1"], "namespace"), (["--namespace", "/1ac"], "namespace")])
def test_run_refuses_bad_disturbances_in_one_line(argv, name):
    proc = subprocess.run([str(BIN / "evtol-planner"), "run", *argv], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert f"'{name}'" in proc.stderr and "Traceback" not in proc.stderr + proc.stdout
    assert len(proc.stderr.strip().splitlines()) == 1


def _run(tmp_path, name, *flags):
    out = tmp_path / f"{name}.json"
    proc = subprocess.run([str(BIN / "evtol-planner"), "run", "--summary-json", str(out), *flags],
                          capture_output=True, text=True, timeout=400)
    print(proc.stdout[-2500:], proc.stderr[-2500:])
    assert proc.returncode == 0
    return json.loads(out.read_text()), proc.stdout


def test_ros_closed_loop_run_under_the_gust_holds_the_bounds_where_open_loop_does_not(tmp_path):
    """Planner, sim and run client as processes on loopback, the closed loop in real time (at 2×
    the re-plans arrive twice as late in plan time and the tracking loop sees twice the delay),
    the open loop, which has no loop to delay, at 4×."""
    gust = ["--gust-m-s", "5", "--gust-start-s", "5", "--gust-length-s", "2"]
    closed, text = _run(tmp_path, "closed", "--closed-loop", *gust, "--record", str(tmp_path), "--name", "clgust")
    assert "re-plans:" in text and "closed loop" in text
    # the recording holds the plan, every re-plan that took effect and the flown path, and its
    # Rerun review shows them (telemetry/rerun_export.py reads them back with bag.py)
    from evtol_planner.telemetry.rerun_export import collect
    bag = next(tmp_path.glob("*_clgust"))
    plan, replans, states, _ = collect(bag)
    assert plan is not None and plan.start_time_s == 0.0
    assert len(replans) == closed["replans"] - closed["failed_replans"] and len(replans) > 3
    assert all(r.start_time_s > 0 for r in replans) and len(states) > 800        # 17 s at 50 Hz
    assert list(bag.glob("*.rrd"))
    open_, _ = _run(tmp_path, "open", *gust, "--real-time-factor", "4")     # no loop to delay: 4× saves 13 s
    for key in ("final_speed_m_s", "planned_final_speed_m_s", "max_altitude_deviation_m", "energy_j", "replans",
                "replan_latency_s", "faults"):
        assert key in closed and key in open_
    assert set(closed["replan_latency_s"]) == {"p50", "p95", "max"}
    assert closed["max_altitude_deviation_m"] <= 2.0
    assert abs(closed["final_speed_m_s"] - 45.0) <= 1.0
    assert closed["replans"] > 10 and open_["replans"] == 0
    assert open_["max_altitude_deviation_m"] > 2.0


@pytest.fixture()
def nodes():
    env = dict(os.environ, PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1")
    procs = [subprocess.Popen([str(BIN / exe), "--ros-args", *args], env=env)
             for exe, args in (("evtol-planner-node", ["-p", "default_intervals:=20"]), ("evtol-sim-node", []))]
    import rclpy
    rclpy.init()
    node = rclpy.create_node("closed_loop_test")
    yield node
    node.destroy_node()
    rclpy.shutdown()
    for p in procs:
        stop(p)


def _closed_loop_goal(node, feedback, states, plans):
    from rclpy.action import ActionClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from evtol_msgs.action import PlanTransition
    from evtol_msgs.msg import AircraftState, TransitionPlan
    node.create_subscription(AircraftState, "/sim/state", states.append, 100)
    node.create_subscription(TransitionPlan, "/planner/latest_plan", plans.append,
                             QoSProfile(depth=200, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                        reliability=ReliabilityPolicy.RELIABLE))
    client = ActionClient(node, PlanTransition, "/planner/plan_transition")
    assert client.wait_for_server(timeout_sec=60)
    assert spin_for(node, 300, lambda: any(i.node_name == "sim" for i in
                                        node.get_subscriptions_info_by_topic("/planner/rotor_setpoints")))
    goal = PlanTransition.Goal(execute=True, execution_mode="closed_loop")
    future = client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    assert spin_for(node, 30, future.done) and future.result().accepted
    return future.result()


def test_ros_cancel_stops_the_replans_and_holds_the_last_setpoint(nodes):
    feedback, states, plans = [], [], []
    handle = _closed_loop_goal(nodes, feedback, states, plans)
    assert spin_for(nodes, 60, lambda: sum(f.phase == "executing" for f in feedback) >= 5)
    cancel = handle.cancel_goal_async()
    assert spin_for(nodes, 10, cancel.done)
    result = handle.get_result_async()
    assert spin_for(nodes, 10, result.done)
    replans_at_cancel, plans_at_cancel = len(feedback), len(plans)
    spin_for(nodes, 3.0)
    assert len(feedback) == replans_at_cancel and len(plans) == plans_at_cancel   # no re-plan after it
    from evtol_msgs.msg import RotorTelemetry
    rotors = []
    nodes.create_subscription(RotorTelemetry, "/sim/rotors", rotors.append, 50)
    spin_for(nodes, 1.5)
    speeds = np.array([[r.lift_front_speed_rad_s, r.lift_rear_speed_rad_s, r.cruise_speed_rad_s] for r in rotors])
    assert len(speeds) > 10 and np.ptp(speeds, axis=0).max() < 1e-9                # the last setpoint, held


def test_ros_replan_failures_injected_mid_flight_keep_the_previous_plan(nodes):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    feedback, states, plans = [], [], []
    handle = _closed_loop_goal(nodes, feedback, states, plans)
    assert spin_for(nodes, 60, lambda: sum(f.phase == "executing" for f in feedback) >= 5)
    setter = nodes.create_client(SetParameters, "/planner/set_parameters")
    assert setter.wait_for_service(timeout_sec=10)
    value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=0)
    future = setter.call_async(SetParameters.Request(parameters=[Parameter(name="replan_max_iterations", value=value)]))
    assert spin_for(nodes, 10, future.done) and future.result().results[0].successful
    injected_at, plans_at = len(feedback), len(plans)
    result = handle.get_result_async()
    assert spin_for(nodes, 90, result.done)
    after = [f for f in feedback[injected_at + 1:] if f.phase == "executing"]
    assert len(after) >= 5 and all(f.replan_status == "Maximum_Iterations_Exceeded" for f in after)
    assert len(plans) <= plans_at + 1                    # (one re-plan may have been under way)
    assert result.result().result.success
    flown = [s for s in states if s.plan_time_s >= 0]
    assert flown[-1].plan_time_s > 14.0                 # flown to the end of the plan in force
    assert max(abs(s.h_m - 100.0) for s in flown) <= 2.0


def test_ros_bad_input_is_refused_naming_the_field_and_the_nodes_keep_serving(nodes):
    """An unknown execution mode, closed loop without execute, NaN and unknown disturbance
    fields, turbulence without a seed: each refused with the field; then a good request works."""
    from evtol_msgs.srv import PlanTransition, SetDisturbance
    plan = nodes.create_client(PlanTransition, "/planner/plan")
    dist = nodes.create_client(SetDisturbance, "/sim/set_disturbance")
    assert plan.wait_for_service(timeout_sec=60) and dist.wait_for_service(timeout_sec=300)

    def call(client, request):
        future = client.call_async(request)
        assert spin_for(nodes, 120, future.done)
        return future.result()
    for request, field in ((PlanTransition.Request(execution_mode="feedback"), "execution_mode"),
                           (PlanTransition.Request(execution_mode="closed_loop"), "execute"),
                           (PlanTransition.Request(initial_u_m_s=float("nan")), "initial_u_m_s")):
        r = call(plan, request)
        assert not r.success and f"'{field}'" in r.message
    for text, field in (('{"wind_x_m_s": NaN}', "wind_x_m_s"), ('{"turbulence": "moderate"}', "seed"),
                        ('{"gust_m_s": Infinity}', "gust_m_s"), ('{"wind": 3}', "unknown"), ("[1, 2]", "JSON object")):
        r = call(dist, SetDisturbance.Request(disturbance_json=text))
        assert not r.success and field in r.message, r.message
        assert json.loads(r.disturbance_json)["wind_x_m_s"] == 0.0            # the world is unchanged
    r = call(dist, SetDisturbance.Request(disturbance_json='{"wind_x_m_s": -5, "turbulence": "light", "seed": 3}'))
    assert r.success and json.loads(r.disturbance_json)["turbulence"] == "light"
    r = call(plan, PlanTransition.Request(initial_u_m_s=20.0))
    assert r.success, r.message


def test_run_refuses_a_gust_after_the_plans_end():
    proc = subprocess.run([str(BIN / "evtol-planner"), "run", "--intervals", "20", "--closed-loop", "--gust-m-s", "3",
                           "--gust-start-s", "40"], capture_output=True, text=True, timeout=300)
    print(proc.stdout[-2000:], proc.stderr[-2000:])
    assert proc.returncode == 2
    # the range ends at the plan's duration (the 20-interval plan's, 17–20 s on the shipped configs)
    match = re.search(r"field 'gust_start_s' = 40.0 is outside the allowed range \[0, (\d+\.\d+)", proc.stderr)
    assert match and 17.0 <= float(match.group(1)) <= 20.0, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
