"""The planner node under bad input and faults: a real planner process on loopback.

Bad requests are answered with the field and its allowed range and the node keeps serving; an
infeasible target is reported as infeasible and nothing is executed; a second goal while one
runs is rejected; a cancel stops the solve within a second and the next goal succeeds."""
import math
import os
import subprocess
import time

import pytest

from helpers import BIN, spin_for, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    import rclpy
    from rclpy.action import ActionClient

    from evtol_msgs.action import PlanTransition as A
    from evtol_msgs.msg import RotorSpeedSetpoint
    from evtol_msgs.srv import PlanTransition as S

    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    log = open(tmp_path_factory.mktemp("planner") / "planner.log", "w")
    proc = subprocess.Popen([str(BIN / "evtol-planner-node"), "--ros-args", "-p", "default_intervals:=20"],
                            stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node("fault_client")
    setpoints = []
    node.create_subscription(RotorSpeedSetpoint, "/planner/rotor_setpoints", setpoints.append, 100)
    service = node.create_client(S, "/planner/plan")
    action = ActionClient(node, A, "/planner/plan_transition")
    assert service.wait_for_service(timeout_sec=60) and action.wait_for_server(timeout_sec=60)
    yield node, service, action, setpoints, proc
    node.destroy_node()
    rclpy.try_shutdown()
    stop(proc)
    log.close()


def _call(node, service, request, timeout=120):
    future = service.call_async(request)
    assert spin_for(node, timeout, future.done, step_s=0.05), "no answer from the planner"
    return future.result()


@pytest.mark.parametrize("field, value", [("final_speed_m_s", math.nan), ("final_speed_m_s", math.inf),
                                          ("mass_kg", -5.0), ("altitude_m", 1e6), ("num_control_points", 3),
                                          ("num_control_points", 97), ("lift_rotor_diameter_m", -1.0),
                                          ("cruise_rotor_diameter_m", math.inf)])
def test_bad_requests_name_field_and_range_and_node_keeps_serving(planner, field, value):
    from evtol_msgs.srv import PlanTransition as S
    node, service, _, _, proc = planner
    response = _call(node, service, S.Request(**{field: value}), timeout=30)
    assert not response.success
    assert field in response.message and "allowed range" in response.message, response.message
    assert proc.poll() is None


def test_infeasible_target_is_reported_and_not_executed(planner):
    """150 m/s is beyond what the cruise rotor's power limit can reach: the goal (with
    execute = true) ends unsuccessful with IPOPT's infeasibility status and no setpoint is sent."""
    from action_msgs.msg import GoalStatus

    from evtol_msgs.action import PlanTransition as A
    node, _, action, setpoints, proc = planner
    setpoints.clear()
    goal = action.send_goal_async(A.Goal(final_speed_m_s=150.0, execute=True))
    assert spin_for(node, 30, goal.done, step_s=0.05) and goal.result().accepted
    result = goal.result().get_result_async()
    assert spin_for(node, 300, result.done, step_s=0.05)
    assert result.result().status == GoalStatus.STATUS_ABORTED
    assert not result.result().result.success
    assert "Infeasible" in result.result().result.message, result.result().result.message
    spin_for(node, 1.0, lambda: False, step_s=0.05)
    assert not setpoints and proc.poll() is None


def test_second_goal_rejected_cancel_within_a_second_then_next_goal_succeeds(planner):
    from action_msgs.msg import GoalStatus

    from evtol_msgs.action import PlanTransition as A
    node, _, action, _, proc = planner
    feedback = []
    # the paper's march on the default aircraft iterates for tens of seconds (hundreds of
    # IPOPT iterations): the cancel cannot arrive after a fast solve has already finished
    first = action.send_goal_async(A.Goal(final_speed_m_s=46.0, transcription="paper"),
                                   feedback_callback=lambda f: feedback.append(f))
    assert spin_for(node, 30, first.done, step_s=0.05) and first.result().accepted
    # the solve is running once feedback arrives: now a second goal must be turned away
    assert spin_for(node, 60, lambda: bool(feedback), step_s=0.05)
    second = action.send_goal_async(A.Goal(final_speed_m_s=47.0))
    assert spin_for(node, 30, second.done, step_s=0.05)
    assert not second.result().accepted
    t_cancel = time.monotonic()
    cancel = first.result().cancel_goal_async()
    result = first.result().get_result_async()
    assert spin_for(node, 30, result.done, step_s=0.05)
    stopped_after_s = time.monotonic() - t_cancel
    print(f"cancel → result after {stopped_after_s:.3f} s, {len(feedback)} feedback messages")
    assert result.result().status == GoalStatus.STATUS_CANCELED
    assert "canceled" in result.result().result.message
    assert stopped_after_s < 1.0
    assert cancel.done()
    third = action.send_goal_async(A.Goal(final_speed_m_s=46.0))
    assert spin_for(node, 30, third.done, step_s=0.05) and third.result().accepted
    final = third.result().get_result_async()
    assert spin_for(node, 300, final.done, step_s=0.05)
    assert final.result().status == GoalStatus.STATUS_SUCCEEDED and final.result().result.success
    assert proc.poll() is None
