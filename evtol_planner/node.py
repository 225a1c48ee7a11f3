"""``planner`` node: a thin ROS 2 shell over the optimizer (evtol_planner.ocp).

Action /planner/plan_transition and service /planner/plan solve in a worker thread (IPOPT
releases the GIL), the latest plan is latched on /planner/plan, and an executed plan streams
/planner/rotor_setpoints in real time from its splines."""
from __future__ import annotations

import threading
import time
import traceback

import numpy as np
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from .ros_main import run_node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from std_srvs.srv import Trigger

from evtol_msgs.action import PlanTransition as PlanTransitionAction
from evtol_msgs.msg import RotorSpeedSetpoint, TransitionPlan
from evtol_msgs.srv import PlanTransition as PlanTransitionSrv

from .config import load_aircraft
from .ocp.cache import ProblemCache
from .request import RequestError, resolve_request
from .ocp.resimulate import schedule_from_plan
from .plan import plan_from_solution
from .ros_convert import plan_to_msg, request_from_msg

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


class PlannerNode(Node):
    def __init__(self):
        super().__init__("planner")
        # read at start (read-only: a later change is refused, not silently ignored); the others
        # are read for every request
        self.declare_parameter("config", "", ParameterDescriptor(description="aircraft YAML ('' = default)", read_only=True))
        self.declare_parameter("setpoint_rate_hz", 50.0, ParameterDescriptor(
            description="setpoint stream rate", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=1000.0)]))
        self.declare_parameter("real_time_factor", 1.0, ParameterDescriptor(
            description="plan seconds per wall second when executing",
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=1000.0)]))
        self.declare_parameter("default_final_speed_m_s", 0.0, ParameterDescriptor(description="0 = config"))
        self.declare_parameter("default_intervals", 0, ParameterDescriptor(description="collocation intervals (0 = 60)"))
        self.aircraft = load_aircraft(self.get_parameter("config").value or None)
        self.cache = ProblemCache(self.aircraft)
        self.group = ReentrantCallbackGroup()
        self.busy = threading.Lock()
        self.plan_pub = self.create_publisher(TransitionPlan, "/planner/plan", LATCHED)
        self.setpoint_pub = self.create_publisher(RotorSpeedSetpoint, "/planner/rotor_setpoints", 100)
        self.latest_plan = None
        self.execution = None
        self._action = ActionServer(self, PlanTransitionAction, "/planner/plan_transition", execute_callback=self.on_execute,
                                    goal_callback=self.on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
                                    callback_group=self.group)
        self.create_service(PlanTransitionSrv, "/planner/plan", self.on_plan_service, callback_group=self.group)
        self.create_service(Trigger, "/planner/execute", self.on_execute_service, callback_group=self.group)
        rate = float(self.get_parameter("setpoint_rate_hz").value)
        self.create_timer(1.0 / rate, self.stream_setpoint, callback_group=self.group)
        self.get_logger().info(f"planner ready with aircraft '{self.aircraft.name}'")

    # -- requests -----------------------------------------------------------------------------
    def _request(self, goal):
        req = request_from_msg(goal)
        defaults = {}
        if not req.final_speed_m_s and self.get_parameter("default_final_speed_m_s").value:
            defaults["final_speed_m_s"] = float(self.get_parameter("default_final_speed_m_s").value)
        if self.get_parameter("default_intervals").value:
            defaults["intervals"] = int(self.get_parameter("default_intervals").value)
        if defaults:
            from dataclasses import replace
            req = replace(req, **defaults)
        return resolve_request(req, self.aircraft)

    def on_goal(self, goal):
        try:
            self._request(goal)
        except RequestError as exc:
            self.get_logger().warn(f"goal rejected: {exc}")
            return GoalResponse.REJECT
        if self.busy.locked():
            self.get_logger().warn("goal rejected: a solve is already running")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _solve(self, goal, on_progress=None, should_stop=None):
        """→ (success, message, plan dict or None). Never raises."""
        try:
            req = self._request(goal)
        except RequestError as exc:
            return False, str(exc), None
        if not self.busy.acquire(blocking=False):
            return False, "busy: a solve is already running; retry when it finishes", None
        try:
            solution = self.cache.solve(req, on_progress=on_progress, should_stop=should_stop)
            plan = plan_from_solution(solution, self.aircraft)
        except Exception as exc:   # a solver failure must never take the node down
            self.get_logger().error(traceback.format_exc())
            return False, f"solver error: {exc}", None
        finally:
            self.busy.release()
        status = plan["solver"]["status"]
        if not plan["success"]:
            return False, f"no feasible plan: IPOPT status {status}", plan
        self.latest_plan = plan
        self.plan_pub.publish(plan_to_msg(plan, self.get_clock().now().to_msg()))
        if goal.execute:
            self.start_execution(plan)
        return True, (f"{status}: E = {plan['energy_j'] / 1e6:.3f} MJ, T = {plan['duration_s']:.2f} s, "
                      f"eta = {100 * plan['efficiency']:.2f} %"), plan

    def on_execute(self, goal_handle):
        result = PlanTransitionAction.Result()

        def progress(p):
            fb = PlanTransitionAction.Feedback(iteration=p.iteration, objective=p.objective,
                                               constraint_violation=p.constraint_violation, elapsed_s=p.elapsed_s)
            goal_handle.publish_feedback(fb)

        ok, message, plan = self._solve(goal_handle.request, progress, lambda: goal_handle.is_cancel_requested)
        result.success, result.message = ok, message
        if plan is not None:
            result.plan = plan_to_msg(plan, self.get_clock().now().to_msg())
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
            result.message = "canceled: " + message
        elif ok:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def on_plan_service(self, request, response):
        ok, message, plan = self._solve(request)
        response.success, response.message = ok, message
        if plan is not None:
            response.plan = plan_to_msg(plan, self.get_clock().now().to_msg())
        return response

    def on_execute_service(self, request, response):
        if self.latest_plan is None:
            response.success, response.message = False, "no plan yet: request one first"
        else:
            self.start_execution(self.latest_plan)
            response.success, response.message = True, f"executing plan of {self.latest_plan['duration_s']:.2f} s"
        return response

    # -- execution: stream the splines in real time ------------------------------------------
    def start_execution(self, plan):
        self.execution = (schedule_from_plan(plan), time.monotonic(), float(plan["duration_s"]))
        self.get_logger().info(f"executing plan ({plan['duration_s']:.2f} s)")
        # plan time 0 goes out now: the sim anchors the plan's start on the stream's first
        # setpoint, so it must not be the timer's first tick up to one period later
        self.stream_setpoint()

    def stream_setpoint(self):
        if self.execution is None:
            return
        schedule, start, duration = self.execution
        t = (time.monotonic() - start) * float(self.get_parameter("real_time_factor").value)
        speeds = schedule(min(t, duration))
        msg = RotorSpeedSetpoint()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.plan_time_s = float(t)
        msg.lift_front_rad_s, msg.lift_rear_rad_s, msg.cruise_rad_s = (float(v) for v in speeds)
        self.setpoint_pub.publish(msg)
        if t >= duration:
            self.get_logger().info("plan executed; holding final setpoint on the sim")
            self.execution = None


def main(args=None):
    run_node(PlannerNode, "evtol-planner-node", threads=4, args=args)


if __name__ == "__main__":
    main()
