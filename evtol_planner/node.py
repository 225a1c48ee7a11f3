"""``planner`` node: a thin ROS 2 shell over the optimizer (evtol_planner.ocp).

Action planner/plan_transition and service planner/plan solve in a worker thread (IPOPT
releases the GIL), the latest plan is latched on planner/latest_plan, and an executed plan
streams planner/rotor_setpoints in real time (names relative to the node's namespace,
names.py). What is streamed is the guidance policy's (evtol_planner.guidance): the plan's
splines open loop; closed loop, the splines plus its tracking law on sim/state, and its
re-plans at ``replan_rate_hz``, each published on planner/latest_plan as it takes effect. A closed-loop goal stays active while it flies, with a
feedback message per re-plan; cancelling it stops the re-plans and holds the last setpoint."""
from __future__ import annotations

import threading
import time
import traceback

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from .ros_main import OutsideExecutor, run_intake, run_node, run_paced, wait_for_subscribers
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from std_srvs.srv import Trigger

from diagnostic_msgs.msg import DiagnosticArray

from evtol_msgs.action import PlanTransition as PlanTransitionAction
from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, TransitionPlan
from evtol_msgs.srv import PlanTransition as PlanTransitionSrv

from . import names
from .diagnostics import OK, WARN, TaskDiagnostics
from .clock_rate import ClockRate
from .config import load_aircraft
from .ocp.cache import ProblemCache
from .request import PlanRequest, RequestError, resolve_request
from .guidance import REPLAN_INTERVALS, Guidance, GuidanceConfig
from .replan_worker import ReplanWorker
from .ocp import ipopt
from .plan import plan_from_solution
from .ros_convert import plan_to_msg, request_from_msg, state_vector

STREAM_LEAD_S = 0.07       # the stream's lead on the sim, in wall seconds (its 50 ms jitter buffer + margin)
OPEN_LOOP_LEAD_S = 2.0    # the same, for a stream of the plan's setpoints alone
STREAM_BURST_MAX = 200     # setpoints per stream tick at most (a fast sim's clock: several per tick)
CLOCK_RATE_WINDOW_S = 0.5  # the sim's clock rate is measured over at least this much wall time
CLOCK_WAIT_S = 5.0         # with use_sim_time, how long a plan waits for the first /clock before it is stamped
LATE_ANCHOR_S = 0.25       # plan time a sim may miss of a stream's start before the stream starts again
RECORDER_WAIT_S = 2.0      # how long a goal waits for a recorder's feedback subscription to reach this node


def missed_start_s(plan_time_s: float, flight_time_s: float) -> float:
    """Plan time a sim skipped of a stream's start, from its first state of the stream: its
    flight time starts with the first setpoint it received, and that setpoint's plan time is
    the anchor, so plan time − flight time (≤ 0 once it re-anchored on a later stream start)."""
    return max(0.0, plan_time_s - flight_time_s)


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
        self.execution = None          # (Guidance, wall start) while a plan is streamed
        self._waiting_for_sim = False  # a plan to stream, and no sim matched to the stream yet
        self._check_anchor = False     # the next state of the stream is checked for a missed start
        self.latest_state, self.latest_state_wall = None, 0.0     # the latest sim/state and when it arrived
        self.clock_rate = ClockRate(CLOCK_RATE_WINDOW_S)    # of sim/state stamps against their arrival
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
        self.setpoint_period_s = 1.0 / float(self.get_parameter("setpoint_rate_hz").value)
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
        execution = self.execution
        if execution is None:
            if self.diagnostics.level("execution") == OK:
                self.diagnostics.set("execution", OK, "idle", publish=False)
        elif not self._waiting_for_sim:           # (while waiting, its WARN stands)
            guidance = execution[0]
            summary = guidance.summary()
            values = {"plan_time_s": f"{self._stream_t:.2f}", "end_s": f"{guidance.end_s:.2f}",
                      "mode": guidance.config.mode, "sim_rate": f"{self.sim_rate():.3f}",
                      "replans": summary["replans"], "failed_replans": summary["failed_replans"]}
            last = guidance.replans[-1] if guidance.replans else None
            failed = last is not None and not last.success
            self.diagnostics.set("execution", WARN if failed else OK,
                                 f"streaming {guidance.config.mode}: {self._stream_t:.2f} of {guidance.end_s:.2f} s"
                                 + (f"; last re-plan {last.status}, flying the previous plan on" if failed else ""),
                                 values, publish=False)
        self.diagnostics.publish_all()

    # -- requests -----------------------------------------------------------------------------
    def on_state(self, msg):
        """The latest sim/state. Its stamp is the sim's clock (sim_node/node.py), so the states
        also give the clock and its rate, held hover or flight."""
        now = time.monotonic()
        self.latest_state, self.latest_state_wall = msg, now
        self.clock_rate.add(now, msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        if self._check_anchor and self._last_sent_s is not None and msg.plan_time_s >= 0:
            self._check_anchor = False
            missed = missed_start_s(msg.plan_time_s, msg.time_s)
            if missed > LATE_ANCHOR_S:
                self._restart_stream(missed)

    def sim_rate(self):
        """Sim seconds per wall second: the rate of the sim's clock over at least the last
        CLOCK_RATE_WINDOW_S of states (clock_rate.py; the last one measured while none
        arrive), else (none measured yet) the ``real_time_factor`` parameter."""
        if self.clock_rate.rate is not None:
            return self.clock_rate.rate
        return float(self.get_parameter("real_time_factor").value)

    def _request(self, goal):
        req = request_from_msg(goal, self.latest_state)
        defaults = {}
        if not req.final_speed_m_s and self.get_parameter("default_final_speed_m_s").value:
            defaults["final_speed_m_s"] = float(self.get_parameter("default_final_speed_m_s").value)
        if self.get_parameter("default_intervals").value:
            defaults["intervals"] = int(self.get_parameter("default_intervals").value)
        if defaults:
            from dataclasses import replace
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
        status = plan["solver"]["status"]
        solver = plan["solver"]
        values = {"status": status, "iterations": solver.get("iterations", ""), "wall_time_s": solver.get("wall_time_s", "")}
        if not plan["success"]:
            self.diagnostics.set("solver", WARN, f"no feasible plan: IPOPT status {status}", values)
            return False, f"no feasible plan: IPOPT status {status}", plan
        self.diagnostics.set("solver", OK, f"{status}: E = {plan['energy_j'] / 1e6:.3f} MJ", values)
        self._wait_for_sim_clock(CLOCK_WAIT_S)
        self.latest_plan = plan
        self.latest_solution = (req, solution)
        self.plan_pub.publish(plan_to_msg(plan, self.get_clock().now().to_msg()))
        if goal.execute:
            self.start_execution(Guidance(self.cache, req, solution, config))
        return True, (f"{status}: E = {plan['energy_j'] / 1e6:.3f} MJ, T = {plan['duration_s']:.2f} s, "
                      f"eta = {100 * plan['efficiency']:.2f} %"), plan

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
        if ok and self.execution is not None and self.execution[0].closed_loop and not goal_handle.is_cancel_requested:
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
        with self.stream_lock:
            self._begin_stream(guidance)
            self._check_anchor = True
        self.get_logger().info(f"executing plan ({guidance.end_s:.2f} s, {guidance.config.mode})")
        # plan time 0 goes out now: the sim anchors the plan's start on the stream's first
        # setpoint, so it must not wait for the stream thread's next tick, up to one period later
        self.stream_setpoint()

    def plan_time_s(self):
        """The stream's plan time, on the sim's clock: once the sim flies this stream, the
        latest state's plan time moved on by the sim's clock since that state's stamp (the
        clock now from its states, clock_rate.py), plus the lead of ``stream_lead_s`` at the
        sim's clock rate (``sim_rate``). A sim at any real_time_factor, or one that falls
        behind on an overloaded machine, sets the pace, and setpoints and the tracking law's
        states stay that lead apart; after a stall of this process the stream catches up at
        once, though the states it takes first are stale. Before that, wall time since the
        start at the sim's clock rate plus the lead; never backwards (a plan time going back
        would start a new stream on the sim)."""
        guidance, start = self.execution
        now = time.monotonic()
        rate = self.sim_rate()
        lead_s = self.stream_lead_s(guidance) * rate
        t = (now - start) * rate + lead_s
        s, received = self.latest_state, self.latest_state_wall
        if s is not None and received >= start and 0.0 <= s.plan_time_s <= t + max(1.0, rate):   # this stream's
            # the sim's plan time now: in flight its plan time and its clock move together, so
            # it is the sim's clock now (clock_rate.py: right after a stall too, when the
            # latest state is a stale one from the queue) plus the latest state's difference
            clock_now = self.clock_rate.clock_at(now)
            if clock_now is None:
                sim_t = s.plan_time_s + (now - received) * rate
            else:
                sim_t = s.plan_time_s + clock_now - (s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec)
            t = sim_t + lead_s
        self._stream_t = max(self._stream_t, t)
        return self._stream_t

    def stream_lead_s(self, guidance):
        """How far ahead of the sim the stream runs, in wall seconds. OPEN_LOOP_LEAD_S when its
        setpoints are the plan's alone (open loop; an aircraft with a tail holds its pitch in
        the sim): they do not age, and this rides out a loaded machine's stalls (measured here:
        gaps of 0.1–1.3 s between 50 Hz ticks with a sim, the re-plan worker's start and a
        subscriber on the 2 cores). STREAM_LEAD_S when they act on the flown state (the
        tracking law): a longer lead is a longer delay in its loop."""
        return STREAM_LEAD_S if guidance.closed_loop else OPEN_LOOP_LEAD_S

    def _flown_state(self):
        """(plan time, state vector) of the latest sim/state on this stream, or None."""
        s = self.latest_state
        if s is None or s.plan_time_s < 0:
            return None
        return s.plan_time_s, state_vector(s)

    def _fly_closed_loop(self, goal_handle, message):
        """Re-plans until the transition is flown or the goal is cancelled; → the result's message."""
        guidance = self.execution[0]
        fb = PlanTransitionAction.Feedback(phase="executing")
        while self.execution is not None and self.execution[0] is guidance:
            if goal_handle.is_cancel_requested:
                self.execution = None        # the sim holds the last setpoint
                self.get_logger().info("closed loop cancelled: re-plans stopped, the sim holds the last setpoint")
                break
            t = self.plan_time_s()
            flown = self._flown_state()
            if t > guidance.end_s or flown is None or not guidance.replan_due(flown[0]):
                time.sleep(0.005)
                continue
            limit = int(self.get_parameter("replan_max_iterations").value)
            record, sol = guidance.replan(flown[0], flown[1], max_iterations=limit, solver=self.replan_worker)
            if not guidance.accept(record, sol, now_s=self.plan_time_s()):
                record, sol = guidance.replans[-1], None
            if sol is not None:
                plan = plan_from_solution(sol, self.aircraft)
                plan["start_time_s"] = record.time_s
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
        """Setpoints up to the stream's plan time, ``setpoint_rate_hz`` per second of plan time:
        one per tick when the sim runs at real time, several when its clock runs faster."""
        with self.stream_lock:          # the stream thread's and start_execution's calls never overlap
            self._stream_setpoints()

    def _restart_stream(self, missed_s):
        """Streams again from plan time 0 (once): the sim anchored this stream on a setpoint
        ``missed_s`` into it, because DDS completed the sim's side of the match after the
        planner's (a loaded machine: 1.35 s seen). Plan time going back re-anchors the sim on
        plan time 0 and drops what it had queued (sim_node.simulator.SetpointSchedule)."""
        with self.stream_lock:
            if self.execution is None:
                return
            self.get_logger().warning(f"the sim missed the first {missed_s:.2f} s of the stream: "
                                      "streaming again from plan time 0")
            self._begin_stream(self.execution[0])
            self._stream_setpoints()

    def _begin_stream(self, guidance):
        """The stream of ``guidance`` from plan time 0, its clock from now (under stream_lock)."""
        self._stream_t, self._last_sent_s = 0.0, None
        self.execution = (guidance, time.monotonic())

    def _sim_listening(self) -> bool:
        """Whether a subscriber other than a recorder is matched to the setpoint stream. The sim
        anchors the plan's start on the first setpoint it gets, so a stream sent before the
        sim matched (discovery takes seconds on a loaded machine) would be flown from its
        middle."""
        recorders = sum(1 for info in self.get_subscriptions_info_by_topic(self.setpoint_pub.topic_name)
                        if info.node_name == names.RECORDER_NODE)
        return self.setpoint_pub.get_subscription_count() > recorders

    def _stream_setpoints(self):
        if self.execution is None:
            return
        guidance, _ = self.execution
        if self._last_sent_s is None and not self._sim_listening():
            # the stream's time starts when a sim listens (plan time 0 goes out first)
            self.execution = (guidance, time.monotonic())
            if not self._waiting_for_sim:
                self._waiting_for_sim = True
                self.get_logger().info(f"waiting for a sim to subscribe to {self.setpoint_pub.topic_name}")
                self.diagnostics.set("execution", WARN, f"waiting for a sim on {self.setpoint_pub.topic_name}")
            return
        self._waiting_for_sim = False
        t = self.plan_time_s()
        duration = guidance.end_s
        flown = self._flown_state()
        seen = () if flown is None else (flown[1], flown[0])
        # the stream starts at plan time 0 exactly (the sim anchors the plan on its first setpoint)
        times = [0.0] if self._last_sent_s is None else []
        sent = 0.0 if self._last_sent_s is None else self._last_sent_s
        while t - sent > 1.5 * self.setpoint_period_s:
            if len(times) >= STREAM_BURST_MAX:
                break                   # the rest next tick, from where this one stopped
            sent += self.setpoint_period_s
            times.append(sent)
        else:
            if t > sent or not times:
                times.append(t)
        t = times[-1]
        for ti in times:
            speeds = guidance.setpoint(min(ti, duration), *seen)
            msg = RotorSpeedSetpoint()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.plan_time_s = float(ti)
            msg.lift_front_rad_s, msg.lift_rear_rad_s, msg.cruise_rad_s = (float(v) for v in speeds)
            msg.elevator_rad = guidance.elevator_rad(min(ti, duration))
            pitch = guidance.pitch_reference(ti)
            if pitch is not None:       # the sim's pitch augmentation holds the plan's pitch
                msg.pitch_hold, (msg.pitch_ref_rad, msg.pitch_rate_ref_rad_s) = True, (float(v) for v in pitch)
            self.setpoint_pub.publish(msg)
        self._last_sent_s = t
        if t >= duration:
            self.get_logger().info("plan executed; holding final setpoint on the sim")
            self.execution = None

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
