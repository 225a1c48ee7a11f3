"""The client side of ``evtol-planner run``: wait for the nodes, send the goal, watch the flight
to its end at the sim's pace, and summarize planned against flown. Its ``ExitCode`` is the
command's exit status (README)."""
from __future__ import annotations

import enum
import sys
import time

from evtol_planner.ros import names

STALL_S = 10.0              # wall seconds without progress of the sim's plan time that end a flight early
PLANNER_WAIT_S = 60.0       # for the planner's action server (and a restarted one)
SIM_WAIT_S = 300.0          # for the sim's setpoint subscription (a fresh machine compiles its kernels first)
RECORDER_WAIT_S = 60.0      # for the recorder's subscriptions
GOAL_TRIES = 12             # goal sends of 10 s each before the planner counts as not answering


class ExitCode(enum.IntEnum):
    OK = 0
    BAD_INPUT = 2           # a field out of its range (the line names it), or a gust after the plan's end
    NO_PLAN = 3             # the solve failed: no feasible plan
    NODES_UNAVAILABLE = 4   # a node did not come up or answer in time, or the goal was rejected
    NO_STATES = 5           # nothing was flown: no sim/state received
    FAULTS = 6              # a node died during the run (restarted; the summary stops at the first fault)


class RunFailed(Exception):
    def __init__(self, code: ExitCode, message: str):
        super().__init__(message)
        self.code = code


class RunClient:
    """The run's rclpy node and what it hears: the sim's states, the latched plans, the goal's
    feedback, and the faults of the supervised children."""

    def __init__(self, node, children, closed_loop: bool):
        from rclpy.action import ActionClient
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from evtol_msgs.action import PlanTransition
        from evtol_msgs.msg import AircraftState, TransitionPlan
        self.node, self.children, self.closed_loop = node, children, closed_loop
        self.states, self.plans, self.replans = [], [], []
        self.flown_to_s = -1.0              # the largest plan time flown so far
        self.faults = []                    # (what happened, index into states then, during the flight?)
        self.flying = False
        self._last_print = 0.0
        node.create_subscription(AircraftState, names.SIM_STATE, self._on_state, 200)
        latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(TransitionPlan, names.LATEST_PLAN, self.plans.append, latched)
        self.action = ActionClient(node, PlanTransition, names.PLAN_ACTION)

    def _on_state(self, msg):
        self.states.append(msg)
        self.flown_to_s = max(self.flown_to_s, msg.plan_time_s)

    def topic(self, name: str) -> str:
        return self.node.resolve_topic_name(name)

    def supervise(self):
        for event in self.children.supervise():
            print(f"[run] fault: {event}", flush=True)
            self.faults.append((event, len(self.states), self.flying))
        return self.faults

    # -- before the goal ----------------------------------------------------------------------
    def wait_for_planner(self) -> None:
        deadline = time.monotonic() + PLANNER_WAIT_S
        while not self.action.wait_for_server(timeout_sec=1.0):
            self.supervise()
            if time.monotonic() > deadline:
                raise RunFailed(ExitCode.NODES_UNAVAILABLE,
                                f"the planner's action server did not appear within {PLANNER_WAIT_S:.0f} s")

    def wait_for_nodes(self, recording: bool) -> None:
        """The planner serving, the sim subscribed (a plan streamed before would be flown from its
        middle) and, when recording, the recorder subscribed to every recorded topic."""
        from evtol_planner.ros.spin import wait_for_subscribers
        self.wait_for_planner()
        if not wait_for_subscribers(self.node, [names.ROTOR_SETPOINTS], "sim", SIM_WAIT_S, self.supervise):
            raise RunFailed(ExitCode.NODES_UNAVAILABLE, f"the sim did not subscribe to "
                            f"{self.topic(names.ROTOR_SETPOINTS)} within {SIM_WAIT_S:.0f} s")
        if recording:
            from evtol_planner.ros.recorder import TOPICS
            if not wait_for_subscribers(self.node, [topic for topic, _ in TOPICS], names.RECORDER_NODE,
                                        RECORDER_WAIT_S, self.supervise):
                raise RunFailed(ExitCode.NODES_UNAVAILABLE,
                                f"the recorder did not subscribe to its topics within {RECORDER_WAIT_S:.0f} s")
            time.sleep(0.3)      # let the publishers' side of discovery catch up as well

    # -- the goal -----------------------------------------------------------------------------
    def _on_feedback(self, message):
        f = message.feedback
        if f.phase == "executing":
            self.replans.append((f.replan_latency_s, f.replan_status))
            self.flying = True
        if time.monotonic() - self._last_print > 2.0:
            self._last_print = time.monotonic()
            if f.phase == "executing":
                print(f"[run] closed loop: {f.replans} re-plans ({f.failed_replans} failed), last "
                      f"{f.replan_latency_s:.3f} s, {f.replan_status}", flush=True)
            else:
                print(f"[run] solving: iteration {f.iteration}, E = {f.objective / 1e6:.3f} MJ, "
                      f"infeasibility {f.constraint_violation:.1e}, {f.elapsed_s:.1f} s", flush=True)

    def _send(self, goal):
        """The goal's handle, resent while no server answers (a restarted planner can look present
        in the graph before it serves: the dead one lingers in discovery)."""
        import rclpy
        for _ in range(GOAL_TRIES):
            future = self.action.send_goal_async(goal, feedback_callback=self._on_feedback)
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
            if future.done():
                break
            self.supervise()
        else:
            raise RunFailed(ExitCode.NODES_UNAVAILABLE, f"the planner did not answer the goal within {10 * GOAL_TRIES} s")
        handle = future.result()
        if not handle.accepted:
            raise RunFailed(ExitCode.NODES_UNAVAILABLE, "goal rejected by the planner")
        return handle

    def plan(self, goal, disturbance):
        """The goal's result; the goal is sent again to a planner restarted mid-solve."""
        import rclpy
        while True:
            handle = self._send(goal)
            result_future = handle.get_result_async()
            planner_restarts = self.children.restarts.get("planner", 0)
            while not result_future.done():
                rclpy.spin_once(self.node, timeout_sec=0.1)
                self.supervise()
                late = gust_past_the_end(disturbance, self.plans)
                if late:        # closed loop: the goal is flying; stop it before the gust would be missed
                    handle.cancel_goal_async()
                    raise RunFailed(ExitCode.BAD_INPUT, late)
                if self.children.restarts.get("planner", 0) != planner_restarts:
                    break           # the planner died mid-solve: ask the new one again
            if result_future.done():
                return result_future.result().result
            print("[run] the planner was restarted during the solve; sending the goal again", flush=True)
            self.wait_for_planner()

    # -- the flight ---------------------------------------------------------------------------
    def fly_until(self, fly_s: float) -> None:
        """Until the sim's states reach ``fly_s`` of plan time: at the sim's pace, not the wall
        clock's (a sim slowed by a loaded machine, or restarted, flies on), but no longer than
        STALL_S of wall time without progress."""
        import rclpy
        self.flying = True
        progress = (self.flown_to_s, time.monotonic())
        while self.flown_to_s < fly_s:
            rclpy.spin_once(self.node, timeout_sec=0.1)
            self.supervise()
            now = time.monotonic()
            if self.flown_to_s > progress[0]:
                progress = (self.flown_to_s, now)
            elif now - progress[1] > STALL_S:
                print(f"[run] the sim's plan time stayed at {max(progress[0], 0.0):.2f} s for {STALL_S:.0f} s: "
                      "summarizing what was flown", flush=True)
                return

    def flown_states(self, fly_s: float):
        """The states of the flight up to the first fault during it (a restarted sim starts over
        from hover; a restarted planner no longer streams this plan)."""
        cut = min([i for _, i, in_flight in self.faults if in_flight], default=len(self.states))
        return [s for s in self.states[:cut] if 0.0 <= s.plan_time_s <= fly_s + 1e-6]


def gust_past_the_end(disturbance, plans):
    """The error when the gust starts after the first plan's end (it would never be flown)."""
    first = next((p for p in plans if p.success and p.start_time_s == 0.0), None)
    if first is not None and disturbance.gust_m_s and disturbance.gust_start_s >= first.duration_s:
        return (f"field 'gust_start_s' = {disturbance.gust_start_s} is outside the allowed range "
                f"[0, {first.duration_s:.2f}) (the plan's duration)")
    return None


def fly(args, children, record_dir, disturbance, namespace="/") -> ExitCode:
    """The run's flight: nodes up, the goal, the flight, the summary; → the exit code."""
    import rclpy
    from rclpy.node import Node

    from evtol_msgs.action import PlanTransition
    from evtol_planner.closed_loop.run_summary import plan_in_force, print_summary, summarize, write_summary_json

    rclpy.init()
    client = RunClient(Node("run_client", namespace=namespace), children, bool(args.closed_loop))
    try:
        client.wait_for_nodes(recording=record_dir is not None)
        goal = PlanTransition.Goal(final_speed_m_s=float(args.final_speed_m_s), execute=True,
                                   execution_mode="closed_loop" if client.closed_loop else "open_loop")
        result = client.plan(goal, disturbance)
        print(f"[run] plan: {result.message}", flush=True)
        if not result.success:
            return ExitCode.NO_PLAN
        plan = result.plan
        late = gust_past_the_end(disturbance, [plan])
        if late:
            raise RunFailed(ExitCode.BAD_INPUT, late)
        in_force = plan_in_force(plan, client.plans)
        end_s = in_force.start_time_s + in_force.duration_s
        fly_s = end_s if args.fly_seconds <= 0 else min(args.fly_seconds, end_s)
        if not client.closed_loop:
            print(f"[run] flying {fly_s:.1f} s of plan time ...", flush=True)
        client.fly_until(fly_s)
        flown = client.flown_states(fly_s)
        if not flown:
            raise RunFailed(ExitCode.NO_STATES, f"no {client.topic(names.SIM_STATE)} received")
        summary = summarize(plan, client.plans, flown, fly_s, client.replans, [e for e, _, _ in client.faults],
                            client.closed_loop)
        print_summary(summary)
        if args.summary_json:
            write_summary_json(args.summary_json, summary)
        if client.faults:
            print(f"[run] {len(client.faults)} fault(s) during the run (the summary stops at the first in flight):")
            for event, _, _ in client.faults:
                print(f"[run]   {event}")
            print(f"[run]   {client.topic(names.SIM_STATE)} messages after the last fault: "
                  f"{len(client.states) - client.faults[-1][1]}")
            return ExitCode.FAULTS
        return ExitCode.OK
    except RunFailed as exc:
        print(f"[run] error: {exc}", file=sys.stderr)
        return exc.code
    finally:
        client.node.destroy_node()
        rclpy.shutdown()
