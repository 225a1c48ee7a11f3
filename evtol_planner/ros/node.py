"""``planner`` node: a thin ROS 2 shell over the optimizer (evtol_planner.ocp).

Action planner/plan_transition and service planner/plan solve in a worker thread (IPOPT
releases the GIL), the latest plan is latched on planner/latest_plan, and an executed plan
streams planner/rotor_setpoints on the sim's clock (stream.py; names relative to the node's
namespace, names.py). What is streamed is the guidance policy's (closed_loop/guidance.py): the
plan's splines open loop; closed loop, the splines plus its tracking law on sim/state, and its
re-plans at ``replan_rate_hz``, each published on planner/latest_plan as it takes effect. A
closed-loop goal stays active while it flies, with a feedback message per re-plan; cancelling
it stops the re-plans and holds the last setpoint."""
from __future__ import annotations

import threading
from dataclasses import replace
import time
import traceback

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from evtol_planner.ros.spin import OutsideExecutor, run_intake, run_node, run_paced, wait_for_subscribers
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from std_srvs.srv import Trigger

from diagnostic_msgs.msg import DiagnosticArray

from evtol_msgs.action import PlanTransition as PlanTransitionAction
from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, TransitionPlan
from evtol_msgs.srv import PlanTransition as PlanTransitionSrv

from evtol_planner.ros import names
from evtol_planner.ros.diagnostics import OK, WARN, TaskDiagnostics
from evtol_planner.ros.stream import SetpointStream
from evtol_planner.config import load_aircraft
from evtol_planner.ocp.cache import ProblemCache
from evtol_planner.request import PlanRequest, RequestError, resolve_request
from evtol_planner.closed_loop.guidance import REPLAN_INTERVALS, Guidance, GuidanceConfig
from evtol_planner.closed_loop.replan_worker import ReplanWorker
from evtol_planner.ocp import ipopt
from evtol_planner.plan import plan_from_solution
from evtol_planner.ros.convert import plan_to_msg, request_from_msg, state_vector

CLOCK_WAIT_S = 5.0         # with use_sim_time, how long a plan waits for the first /clock before it is stamped
RECORDER_WAIT_S = 2.0      # how long a goal waits for a recorder's feedback subscription to reach this node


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
        self.declare_parameter("replan_rate_hz", 5.0, ParameterDescriptor(
            description="closed loop: re-plans per second of plan time",
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=50.0)]))
        self.declare_parameter("replan_max_iterations", ipopt.REPLAN_MAX_ITERATIONS, ParameterDescriptor(
            description="closed loop: IPOPT iterations a re-plan may take before it is late (0 makes every "
                        "re-plan fail: a fault injection)",
            integer_range=[IntegerRange(from_value=0, to_value=3000, step=1)]))
        self.aircraft = load_aircraft(self.get_parameter("config").value or None)
        self.cache = ProblemCache(self.aircraft)
        self.group = ReentrantCallbackGroup()
        self.busy = threading.Lock()
        self.stream_lock = threading.Lock()
        self.plan_pub = self.create_publisher(TransitionPlan, names.LATEST_PLAN, LATCHED)
        self.setpoint_pub = self.create_publisher(RotorSpeedSetpoint, names.ROTOR_SETPOINTS, 100)
        self.latest_plan = None
        self.latest_solution = None    # (request, Solution) of the latest plan, for planner/execute
        self.latest_state = None       # the latest sim/state message (a request may start from it)
        self.setpoint_period_s = 1.0 / float(self.get_parameter("setpoint_rate_hz").value)
        self.stream = SetpointStream(self.setpoint_period_s, float(self.get_parameter("real_time_factor").value))
        # sim/state is taken by a thread of its own (_run_intake), not by the executor, like the
        # stream: the closed loop's input and output never wait on an executor turn
        self.state_sub = self.create_subscription(AircraftState, names.SIM_STATE, self.on_state, 10,
                                                  callback_group=OutsideExecutor())
        self._action = ActionServer(self, PlanTransitionAction, names.PLAN_ACTION, execute_callback=self.on_execute,
                                    goal_callback=self.on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
                                    callback_group=self.group)
        self.create_service(PlanTransitionSrv, names.PLAN_SERVICE, self.on_plan_service, callback_group=self.group)
        self.create_service(Trigger, names.EXECUTE_SERVICE, self.on_execute_service, callback_group=self.group)
        # re-plans run in a process of their own (replan_worker.py), its problem built now
        warm = resolve_request(PlanRequest(intervals=REPLAN_INTERVALS, initial_u_m_s=1.0), self.aircraft)
        self.replan_worker = ReplanWorker(self.get_parameter("config").value, warm)
        # the stream is paced by the sim's clock rate against the steady clock, so it never
        # waits on /clock (with use_sim_time:=true the stamps still follow it); it is a thread
        # of its own, not an executor timer: over ROS the executor's timer went uncalled for
        # up to 2.4 s at a time with the process otherwise idle (benchmarks/guam_ros_runs.py)
        self.stopping = threading.Event()
        self.streamer = threading.Thread(target=self._run_stream, name="setpoint-stream", daemon=True)
        self.intake = threading.Thread(target=self._run_intake, name="state-intake", daemon=True)
        self.diagnostics = TaskDiagnostics(self, self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10),
                                           "evtol_planner")
        self.diagnostics.set("solver", OK, "ready: no request yet", publish=False)
        self.diagnostics.set("execution", OK, "idle", publish=False)
        self.create_timer(1.0, self.report, callback_group=self.group, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.streamer.start()
        self.intake.start()
        self.get_logger().info(f"planner ready with aircraft '{self.aircraft.name}'")

    def report(self):
        """The planner's tasks on /diagnostics once a second: the solver's last result and the
        execution (stream, re-plans)."""
        guidance, t = self.stream.guidance, self.stream.stream_t_s
        if guidance is None:
            if self.diagnostics.level("execution") == OK:
                self.diagnostics.set("execution", OK, "idle", publish=False)
        elif not self.stream.waiting_for_sim:           # (while waiting, its WARN stands)
            summary = guidance.summary()
            values = {"plan_time_s": f"{t:.2f}", "end_s": f"{guidance.end_s:.2f}",
                      "mode": guidance.config.mode, "sim_rate": f"{self.stream.sim_rate():.3f}",
                      "replans": summary["replans"], "failed_replans": summary["failed_replans"]}
            last = guidance.replans[-1] if guidance.replans else None
            failed = last is not None and not last.success
            self.diagnostics.set("execution", WARN if failed else OK,
                                 f"streaming {guidance.config.mode}: {t:.2f} of {guidance.end_s:.2f} s"
                                 + (f"; last re-plan {last.status}, flying the previous plan on" if failed else ""),
                                 values, publish=False)
        self.diagnostics.publish_all()

    # -- requests -----------------------------------------------------------------------------
    def on_state(self, msg):
        """The latest sim/state. Its stamp is the sim's clock (sim_node/node.py), so the states
        also give the stream its clock and rate, held hover or flight."""
        self.latest_state = msg
        missed = self.stream.on_state(time.monotonic(), msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                                      msg.plan_time_s, msg.time_s, state_vector(msg))
        if missed:
            # DDS completed the sim's side of the match after the planner's (a loaded machine:
            # 1.35 s seen); plan time going back re-anchors the sim on plan time 0
            self.get_logger().warning(f"the sim missed the first {missed:.2f} s of the stream: "
                                      "streaming again from plan time 0")
            self.stream_setpoint()

    def _request(self, goal):
        req = request_from_msg(goal, self.latest_state)
        defaults = {}
        if not req.final_speed_m_s and self.get_parameter("default_final_speed_m_s").value:
            defaults["final_speed_m_s"] = float(self.get_parameter("default_final_speed_m_s").value)
        if self.get_parameter("default_intervals").value:
            defaults["intervals"] = int(self.get_parameter("default_intervals").value)
        if defaults:
            req = replace(req, **defaults)
        return resolve_request(req, self.aircraft)

    def _guidance_config(self, goal):
        mode = getattr(goal, "execution_mode", "") or "open_loop"
        config = GuidanceConfig(mode=mode, replan_rate_hz=float(self.get_parameter("replan_rate_hz").value))
        if config.mode == "closed_loop" and not goal.execute:
            raise RequestError("execute", False, "true when execution_mode is 'closed_loop'")
        return config

    def on_goal(self, goal):
        try:
            self._request(goal)
            self._guidance_config(goal)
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
            config = self._guidance_config(goal)
        except RequestError as exc:
            return False, str(exc), None
        if not self.busy.acquire(blocking=False):
            return False, "busy: a solve is already running; retry when it finishes", None
        try:
            solution = self.cache.solve(req, on_progress=on_progress, should_stop=should_stop)
            plan = plan_from_solution(solution, self.aircraft)
        except Exception as exc:   # a solver failure must never take the node down
            self.get_logger().error(traceback.format_exc())
            self.diagnostics.set("solver", WARN, f"solver error: {exc}")
            return False, f"solver error: {exc}", None
        finally:
            self.busy.release()
        status = plan.solver["status"]
        solver = plan.solver
        values = {"status": status, "iterations": solver.get("iterations", ""), "wall_time_s": solver.get("wall_time_s", "")}
        if not plan.success:
            self.diagnostics.set("solver", WARN, f"no feasible plan: IPOPT status {status}", values)
            return False, f"no feasible plan: IPOPT status {status}", plan
        self.diagnostics.set("solver", OK, f"{status}: E = {plan.energy_j / 1e6:.3f} MJ", values)
        self._wait_for_sim_clock(CLOCK_WAIT_S)
        self.latest_plan = plan
        self.latest_solution = (req, solution)
        self.plan_pub.publish(plan_to_msg(plan, self.get_clock().now().to_msg()))
        if goal.execute:
            self.start_execution(Guidance(self.cache, req, solution, config))
        return True, (f"{status}: E = {plan.energy_j / 1e6:.3f} MJ, T = {plan.duration_s:.2f} s, "
                      f"eta = {100 * plan.efficiency:.2f} %"), plan

    def _wait_for_sim_clock(self, timeout_s: float):
        """With use_sim_time, until the first /clock arrived (at most ``timeout_s``): before it
        the node's time is 0, and the plan would be stamped 0 instead of simulation time."""
        if not self.get_parameter("use_sim_time").value:
            return
        end = time.monotonic() + timeout_s
        while self.get_clock().now().nanoseconds == 0 and time.monotonic() < end:
            time.sleep(0.01)

    def on_execute(self, goal_handle):
        result = PlanTransitionAction.Result()

        def progress(p):
            fb = PlanTransitionAction.Feedback(phase="solving", iteration=p.iteration, objective=p.objective,
                                               constraint_violation=p.constraint_violation, elapsed_s=p.elapsed_s)
            goal_handle.publish_feedback(fb)

        self._wait_for_recorders(RECORDER_WAIT_S)
        ok, message, plan = self._solve(goal_handle.request, progress, lambda: goal_handle.is_cancel_requested)
        streaming = self.stream.guidance
        if ok and streaming is not None and streaming.closed_loop and not goal_handle.is_cancel_requested:
            message = self._fly_closed_loop(goal_handle, message)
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

    def _wait_for_recorders(self, timeout_s: float):
        """A recorder records the solve's feedback from its first iteration: with a recorder in
        this namespace, until this node's own discovery (the publishing side's) shows it
        subscribed to the feedback topic, at most ``timeout_s``. (`evtol-planner run` sees the
        recorder subscribed before its goal, but another node seeing it first left a fast
        solve's feedback unrecorded.)"""
        namespace = self.get_namespace()
        if any(name == names.RECORDER_NODE and ns == namespace for name, ns in self.get_node_names_and_namespaces()):
            wait_for_subscribers(self, [names.PLAN_FEEDBACK], names.RECORDER_NODE, timeout_s, poll_s=0.02)

    def on_plan_service(self, request, response):
        ok, message, plan = self._solve(request)
        response.success, response.message = ok, message
        if plan is not None:
            response.plan = plan_to_msg(plan, self.get_clock().now().to_msg())
        return response

    def on_execute_service(self, request, response):
        if self.latest_solution is None:
            response.success, response.message = False, "no plan yet: request one first"
        else:
            req, solution = self.latest_solution
            self.start_execution(Guidance(self.cache, req, solution))
            response.success, response.message = True, f"executing plan of {solution.duration_s:.2f} s"
        return response

    # -- execution: the guidance policy's setpoints in real time -------------------------------
    def start_execution(self, guidance):
        self.stream.start(guidance, time.monotonic())
        self.get_logger().info(f"executing plan ({guidance.end_s:.2f} s, {guidance.config.mode})")
        # plan time 0 goes out now: the sim anchors the plan's start on the stream's first
        # setpoint, so it must not wait for the stream thread's next tick, up to one period later
        self.stream_setpoint()

    def _fly_closed_loop(self, goal_handle, message):
        """Re-plans until the transition is flown or the goal is cancelled; → the result's message."""
        guidance = self.stream.guidance
        fb = PlanTransitionAction.Feedback(phase="executing")
        while self.stream.guidance is guidance:
            if goal_handle.is_cancel_requested:
                self.stream.stop()        # the sim holds the last setpoint
                self.get_logger().info("closed loop cancelled: re-plans stopped, the sim holds the last setpoint")
                break
            t = self.stream.plan_time_s(time.monotonic())
            flown = self.stream.flown_state()
            if t > guidance.end_s or flown is None or not guidance.replan_due(flown.plan_time_s):
                time.sleep(0.005)
                continue
            limit = int(self.get_parameter("replan_max_iterations").value)
            record, sol = guidance.replan(flown.plan_time_s, flown.state, max_iterations=limit, solver=self.replan_worker)
            if not guidance.accept(record, sol, now_s=self.stream.plan_time_s(time.monotonic())):
                record, sol = guidance.replans[-1], None
            if sol is not None:
                plan = replace(plan_from_solution(sol, self.aircraft), start_time_s=record.time_s)
                self.latest_plan = plan
                self.plan_pub.publish(plan_to_msg(plan, self.get_clock().now().to_msg()))
            else:
                self.get_logger().warn(f"re-plan at {record.time_s:.2f} s failed ({record.status}): "
                                       "flying the previous plan on")
            summary = guidance.summary()
            fb.replans, fb.failed_replans = summary["replans"], summary["failed_replans"]
            fb.replan_latency_s, fb.energy_to_go_j = record.latency_s, record.energy_to_go_j
            fb.replan_status = record.status
            goal_handle.publish_feedback(fb)
        s = guidance.summary()
        lat = s["replan_latency_s"]
        return (f"{message}; closed loop: {s['replans']} re-plans, {s['failed_replans']} failed"
                + (f", latency p50 {lat['p50']:.3f} s, p95 {lat['p95']:.3f} s" if s["replans"] else ""))

    def stream_setpoint(self):
        """The stream's setpoints due now (stream.py), published: one per tick when the sim runs
        at real time, several when its clock runs faster."""
        with self.stream_lock:          # the stream thread's and the node's calls never overlap
            was_waiting, streaming = self.stream.waiting_for_sim, self.stream.guidance is not None
            due = self.stream.tick(time.monotonic(), self._sim_listening())
            if self.stream.waiting_for_sim and not was_waiting:
                topic = self.setpoint_pub.topic_name
                self.get_logger().info(f"waiting for a sim to subscribe to {topic}")
                self.diagnostics.set("execution", WARN, f"waiting for a sim on {topic}")
            for sp in due:
                self.setpoint_pub.publish(self._setpoint_msg(sp))
            if streaming and self.stream.guidance is None and due:
                self.get_logger().info("plan executed; holding final setpoint on the sim")

    def _setpoint_msg(self, sp) -> RotorSpeedSetpoint:
        msg = RotorSpeedSetpoint()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.plan_time_s = sp.plan_time_s
        msg.lift_front_rad_s, msg.lift_rear_rad_s, msg.cruise_rad_s = sp.lift_front_rad_s, sp.lift_rear_rad_s, sp.cruise_rad_s
        msg.elevator_rad = sp.elevator_rad
        if sp.pitch_reference is not None:   # the sim's pitch augmentation holds the plan's pitch
            msg.pitch_hold, (msg.pitch_ref_rad, msg.pitch_rate_ref_rad_s) = True, sp.pitch_reference
        return msg

    def _sim_listening(self) -> bool:
        """Whether a subscriber other than a recorder is matched to the setpoint stream. The sim
        anchors the plan's start on the first setpoint it gets, so a stream sent before the
        sim matched (discovery takes seconds on a loaded machine) would be flown from its
        middle."""
        recorders = sum(1 for info in self.get_subscriptions_info_by_topic(self.setpoint_pub.topic_name)
                        if info.node_name == names.RECORDER_NODE)
        return self.setpoint_pub.get_subscription_count() > recorders

    def _run_stream(self):
        """The stream's thread: ``stream_setpoint`` every setpoint period of the steady clock."""
        run_paced(self, "setpoint stream", self.setpoint_period_s, self.stream_setpoint, self.stopping)

    def _run_intake(self):
        """The intake's thread: ``on_state`` for each sim/state as it arrives."""
        run_intake(self, "state intake", self.state_sub, self.on_state, self.stopping)

    def destroy_node(self):
        self.stopping.set()
        for thread in (self.streamer, self.intake):
            if thread.is_alive():
                thread.join(timeout=2.0)
        self.replan_worker.close()
        super().destroy_node()


def main(args=None):
    run_node(PlannerNode, "evtol-planner-node", threads=4, args=args)


if __name__ == "__main__":
    main()
