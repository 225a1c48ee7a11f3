"""``sim`` node: a thin ROS 2 shell over evtol_planner.sim.simulator (all physics lives in evtol_planner.model).

The sim owns simulation time. It publishes ``rosgraph_msgs/Clock`` on ``/clock`` (parameter
``publish_clock``), so nodes started with ``use_sim_time:=true`` run on it; its own pacing uses
the steady clock at ``real_time_factor``. It is live from its start: until the first setpoint of
a stream (and after ``sim/reset``) it holds the aircraft at hover trim at the configured
altitude, the lift rotors at trim speed, and publishes state, rotors and odometry at its
telemetry rate with ``plan_time_s`` = −1. Flight time (``AircraftState.time_s``, the clock of
the disturbances) starts with the stream. An aircraft with a tail holds the plan's pitch that a
setpoint with ``pitch_hold`` carries with its pitch augmentation at every physics step
(evtol_planner/model/pitch_hold.py, Simulator.step_many)."""
from __future__ import annotations

import functools
import json
import math
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time as RosTime
from rosgraph_msgs.msg import Clock as ClockMsg
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from evtol_planner.ros.spin import run_node, run_paced, take_queued
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from std_srvs.srv import Trigger

from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, RotorTelemetry
from evtol_msgs.srv import SetDisturbance
from evtol_planner.config import load_aircraft
from evtol_planner.model.wind import air_relative_velocity_m_s
from evtol_planner.sim.disturbances import Disturbance, DisturbanceError
from evtol_planner.ros import names
from evtol_planner.ros.diagnostics import ERROR, OK, WARN, TaskDiagnostics
from evtol_planner.sim.setpoints import (SetpointError, SetpointSchedule, validate_elevator, validate_pitch_reference,
                                validate_setpoint)
from evtol_planner.sim.simulator import Simulator
from sim_node.stream_monitor import StreamWindow


LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
SETPOINT_DRAIN_MAX = 200    # setpoints taken per callback (~6 ms): a burst never starves the step timer
TELEMETRY_WALL_MAX_HZ = 200.0   # telemetry per wall second at most (a fast sim thins it in sim time)
HOLD_PUBLISH_MAX = 20       # held-hover messages per tick at most (after a stall the clock skips ahead)


def _range(lo, hi, text):
    """Every sim parameter is read once, at start: read-only, so a later change is refused
    instead of silently ignored."""
    return ParameterDescriptor(description=text, read_only=True,
                               floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)])


def _locked(method):
    """Runs ``method`` under the node's lock (the step loop is another thread)."""
    @functools.wraps(method)
    def run(self, *args):
        with self.lock:
            return method(self, *args)
    return run


class SimNode(Node):
    def __init__(self):
        super().__init__("sim")
        self.declare_parameter("config", "", ParameterDescriptor(description="aircraft YAML ('' = default)", read_only=True))
        self.declare_parameter("physics_rate_hz", 200.0, _range(1.0, 2000.0, "fixed RK4 step rate"))
        self.declare_parameter("publish_rate_hz", 50.0, _range(0.0, 2000.0, "telemetry rate per sim second: state, "
                                                               "rotors, odometry (0 = every step)"))
        self.declare_parameter("real_time_factor", 1.0, _range(0.01, 1000.0, "sim seconds per wall second"))
        self.declare_parameter("publish_clock", True, ParameterDescriptor(
            description="publish rosgraph_msgs/Clock on /clock (for nodes with use_sim_time)", read_only=True))
        self.declare_parameter("setpoint_timeout_s", 0.5, _range(0.01, 60.0, "report when setpoints stop"))
        self.declare_parameter("altitude_m", 0.0, _range(0.0, 5000.0, "initial altitude (0 = config)"))
        self.declare_parameter("setpoint_buffer_s", 0.05, _range(0.0, 5.0, "start this long after the first setpoint "
                                                                "so later ones are queued before they are due"))
        self.declare_parameter("edgewise_inflow", "dynamic", ParameterDescriptor(
            description="annulus inflow of a rotor_flow: edgewise aircraft: dynamic or quasi_steady", read_only=True))
        gp = lambda n: self.get_parameter(n).value
        disturbance = self._declare_disturbance()
        self.aircraft = load_aircraft(gp("config") or None)
        self.rate_hz = float(gp("physics_rate_hz"))
        self.rtf = float(gp("real_time_factor"))
        self.timeout_s = float(gp("setpoint_timeout_s"))
        self.buffer_s = float(gp("setpoint_buffer_s"))
        try:
            self.sim = Simulator(self.aircraft, 1.0 / self.rate_hz, gp("altitude_m") or None, disturbance=disturbance,
                                 edgewise_inflow=gp("edgewise_inflow"))
        except ValueError as exc:        # a start-time parameter out of its range: one line, no traceback
            raise SystemExit(f"evtol-sim-node: error: {exc}")
        publish_rate = min(float(gp("publish_rate_hz")) or self.rate_hz, TELEMETRY_WALL_MAX_HZ / self.rtf)
        self.publish_every = max(1, round(self.rate_hz / publish_rate))
        self.publish_period_s = self.publish_every / self.rate_hz
        self.state_pub = self.create_publisher(AircraftState, names.SIM_STATE, 100)
        self.rotor_pub = self.create_publisher(RotorTelemetry, names.SIM_ROTORS, 100)
        self.odom_pub = self.create_publisher(Odometry, names.SIM_ODOM, 100)
        self.clock_pub = self.create_publisher(ClockMsg, names.CLOCK, 10) if gp("publish_clock") else None
        self.diagnostics = TaskDiagnostics(self, self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 50), "evtol_sim")
        self.disturbance_pub = self.create_publisher(String, names.SIM_DISTURBANCE, LATCHED)
        self.create_service(SetDisturbance, names.SIM_SET_DISTURBANCE, self.on_set_disturbance)
        self.publish_disturbance()
        # KEEP_ALL: a burst of setpoints is queued, never overwritten unseen
        self.setpoint_sub = self.create_subscription(
            RotorSpeedSetpoint, names.ROTOR_SETPOINTS, self.on_setpoint,
            QoSProfile(depth=100, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
        self.create_service(Trigger, names.SIM_RESET, self.on_reset)
        self.schedule = SetpointSchedule()
        self.last_setpoint_wall = None      # None: no stream since start or reset (the sim holds hover)
        self.timed_out = False
        self.rejected = 0
        self.accepted = 0
        self.steps = 0
        self.overruns = 0
        self.reported_overruns = 0
        self.step_cost_s = 0.0
        # simulation time: the clock runs from start (held hover included); flight time
        # (self.sim.sim.time_s) runs while a stream is flown, clock = flight time + offset
        self.clock_s, self.clock_offset_s = 0.0, 0.0
        self.next_hold_publish_s = 0.0
        self.wall_anchor, self.clock_anchor_s = time.monotonic(), 0.0
        self.window = StreamWindow(self.clock_s)
        self.diagnostics.set("setpoints", OK, "no stream: holding hover trim", publish=False)
        steady = Clock(clock_type=ClockType.STEADY_TIME)    # pacing never waits on /clock, not even its own
        self.create_timer(1.0, self.report, clock=steady)
        # the step loop is a thread of its own, not an executor timer: an executor turn costs
        # far more than a tick's physics (benchmarks/sim.py); the executor takes the setpoints
        # and serves the services and the report, under the same lock
        self.lock = threading.RLock()
        # a tick per telemetry message (its wall period, within 5–20 ms): the steps between two
        # ticks are flown in one batch at their own sim times (timed setpoints are applied per
        # step), and a tick's Python costs more than the steps it flies
        self.tick_period_s = min(max(self.publish_period_s / self.rtf, 0.005), 0.02)
        self.stopping = threading.Event()
        # the executor's thread (services, the report) and the step loop hand the GIL over
        # within 0.5 ms, not Python's default 5 ms
        sys.setswitchinterval(0.0005)
        self.stepper = threading.Thread(target=self.run_steps, name="sim-steps", daemon=True)
        self.stepper.start()

    def run_steps(self):
        """The step loop's thread: ``tick`` (under the lock) every tick period; behind, tick()
        re-anchors the clock."""
        def locked_tick():
            with self.lock:
                self.tick()
        run_paced(self, "step loop", self.tick_period_s, locked_tick, self.stopping)

    def destroy_node(self):
        self.stopping.set()
        if self.stepper.is_alive():
            self.stepper.join(timeout=2.0)
        super().destroy_node()

    def _declare_disturbance(self) -> Disturbance:
        """The disturbance parameters (read at start; sim/set_disturbance changes them later).
        Bad values end the start with the field and its range (run_node prints one line)."""
        defaults = Disturbance()
        values = {}
        for name, default in defaults.to_dict().items():
            kind = {"gust_direction": "one of vertical, horizontal", "turbulence": "none, light, moderate or severe"}
            text = kind.get(name, "disturbance (evtol_planner/sim/disturbances.py)")
            descriptor = ParameterDescriptor(description=text, read_only=True)
            values[name] = self.declare_parameter(name, default, descriptor).value
        try:
            return Disturbance.from_dict({k: (int(v) if k == "seed" else v) for k, v in values.items()})
        except DisturbanceError as exc:
            raise SystemExit(f"evtol-sim-node: error: {exc}")

    def publish_disturbance(self):
        self.disturbance_pub.publish(String(data=self.sim.disturbance.to_json()))

    @_locked
    def on_set_disturbance(self, request, response):
        """Bad JSON or values are refused with the field and its range; the world is unchanged."""
        try:
            values = json.loads(request.disturbance_json or "{}")
            if not isinstance(values, dict):
                raise DisturbanceError("disturbance_json must be a JSON object of Disturbance fields")
            self.sim.set_disturbance(Disturbance.from_dict(values))
        except (json.JSONDecodeError, DisturbanceError, TypeError) as exc:
            response.success, response.message = False, f"refused: {exc}"
        else:
            response.success, response.message = True, "disturbance set"
            self.publish_disturbance()
            self.get_logger().info(f"disturbance: {self.sim.disturbance.to_json()}")
        response.disturbance_json = self.sim.disturbance.to_json()
        return response

    # -- callbacks ---------------------------------------------------------------------------
    @_locked
    def on_setpoint(self, msg: RotorSpeedSetpoint):
        """Takes this setpoint and every one already queued behind it (up to
        ``SETPOINT_DRAIN_MAX``, ros/spin.py take_queued): a burst costs one executor turn, not one
        per message (measured: ~500 setpoints/s before, ~4400/s after)."""
        self.take_setpoint(msg)
        for queued in take_queued(self.setpoint_sub, SETPOINT_DRAIN_MAX):
            self.take_setpoint(queued)


    def take_setpoint(self, msg: RotorSpeedSetpoint):
        try:
            speeds = validate_setpoint([msg.lift_front_rad_s, msg.lift_rear_rad_s, msg.cruise_rad_s],
                                       self.aircraft.limits.rotor_speed_max_rad_s)
            elevator = validate_elevator(msg.elevator_rad, self.aircraft)
            pitch = validate_pitch_reference(msg.pitch_hold, msg.pitch_ref_rad, msg.pitch_rate_ref_rad_s, self.aircraft)
            if not math.isfinite(msg.plan_time_s):
                raise SetpointError(f"field 'plan_time_s' = {msg.plan_time_s} is not finite")
        except SetpointError as exc:
            self.rejected += 1
            self.window.rejected(str(exc))
            self.diagnostics.set("setpoints", ERROR, f"setpoint rejected: {exc}", {"rejected": self.rejected})
            return
        self.accepted += 1
        now = time.monotonic()
        t_flight = self.sim.sim.time_s
        if self.last_setpoint_wall is not None and msg.plan_time_s >= 0 and self.schedule.anchor_s is not None:
            self.window.setpoint(now, msg.plan_time_s, msg.plan_time_s - (t_flight - self.schedule.anchor_s))
        # [Ω (3), δ_e, θ_ref, q_ref]: the reference NaN without a pitch hold
        self.schedule.push(msg.plan_time_s, np.concatenate([speeds, [elevator], pitch]), t_flight)
        if self.last_setpoint_wall is None:
            first = self.schedule.due(t_flight)                                # the stream's first
            self.sim.set_rotor_speeds(first[:3], first[3])
            # a jitter buffer: flight time starts this long (in wall time) after the stream's
            # first setpoint, so each setpoint has arrived before it is due (delivery jitter
            # would otherwise delay it by that much); the clock runs on meanwhile
            self.clock_offset_s = self.clock_s + self.buffer_s * self.rtf - t_flight
        self.last_setpoint_wall = now
        if self.timed_out:
            self.timed_out = False
            self.diagnostics.set("setpoints", OK, "setpoints resumed")
        if msg.plan_time_s < 0 and self.rtf <= 1.0:
            # an on-arrival setpoint is flown now: the next step may run up to one step ahead
            # of the wall clock (the following tick then waits), so it does not wait for the
            # step clock, and its state goes out at once whatever the telemetry rate (latency:
            # processing only, not up to one physics or telemetry period)
            self.tick(lead_s=self.sim.step_s, publish_now=True)

    @_locked
    def on_reset(self, request, response):
        self.sim.reset()
        self.schedule.clear()
        self.last_setpoint_wall, self.timed_out = None, False
        self.next_hold_publish_s = self.clock_s
        self.diagnostics.set("setpoints", OK, "reset: holding hover trim")
        response.success, response.message = True, "reset to hover trim at the initial altitude"
        return response

    def tick(self, lead_s=0.0, publish_now=False):
        now = time.monotonic()
        if (self.last_setpoint_wall is not None and not self.timed_out and not self.schedule.pending
                and now - self.last_setpoint_wall > self.timeout_s):   # none for timeout_s, none queued
            self.timed_out = True
            self.diagnostics.set("setpoints", WARN, f"setpoint timeout: none for {self.timeout_s} s, holding last",
                                 {"hold_lift_front_rad_s": self.sim.speeds[0]})
        target = self.clock_anchor_s + (now - self.wall_anchor) * self.rtf + lead_s
        if self.last_setpoint_wall is None:
            self.hold(target)
        else:
            self.fly(target - self.clock_offset_s, now, publish_now)
        if self.last_setpoint_wall is None:
            self.clock_s = max(self.clock_s, target)
        else:       # the clock is flight time + offset (the jitter buffer's wait: the target)
            self.clock_s = max(self.clock_s, min(target, self.sim.sim.time_s + self.clock_offset_s))
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMsg(clock=RosTime(nanoseconds=round(self.clock_s * 1e9)).to_msg()))

    def hold(self, target_s):
        """Hover trim held (no stream): the clock runs, the aircraft and its flight time stay;
        telemetry at its rate."""
        due = int((target_s - self.next_hold_publish_s) / self.publish_period_s) + 1
        if due > HOLD_PUBLISH_MAX:                       # after a stall: no burst of stale messages
            self.next_hold_publish_s = target_s
            due = 1
        for _ in range(max(0, due)):
            self.clock_s = self.next_hold_publish_s
            self.publish(self.sim.last_outputs)
            self.next_hold_publish_s += self.publish_period_s

    def fly(self, target_s, now, publish_now=False):
        """Flight time stepped up to ``target_s``, publishing every ``publish_every`` steps."""
        budget_end = now + 0.05      # never block the executor for long
        h = self.sim.step_s
        while self.sim.sim.time_s + 1e-12 < target_s:
            # the steps due now, up to the next publish, flown in one batch (Simulator.step_many)
            due = max(1, int(math.ceil((target_s - self.sim.sim.time_s) / h - 1e-9)))
            n = min(due, self.publish_every - self.steps % self.publish_every)
            t0 = time.perf_counter()
            t_sim = self.sim.sim.time_s
            controls = []
            for i in range(n):
                s = self.schedule.due(t_sim + i * h)
                controls.append(np.concatenate([self.sim.speeds, [self.sim.elevator_rad, np.nan, np.nan]])
                                if s is None else s)
            controls = np.asarray(controls)
            # with a tail, the vehicle's pitch augmentation on each step's reference (Simulator.step_many)
            self.sim.step_many(controls[:, :3], controls[:, 3], pitch_reference=controls[:, 4:6])
            cost = (time.perf_counter() - t0) / n
            self.step_cost_s = 0.95 * self.step_cost_s + 0.05 * cost if self.steps else cost
            self.steps += n
            self.clock_s = max(self.clock_s, self.sim.sim.time_s + self.clock_offset_s)
            if self.steps % self.publish_every == 0:
                self.publish(self.sim.last_outputs)
            if time.monotonic() > budget_end:
                self.overruns += 1
                # fall behind gracefully: re-anchor the clock to the wall clock
                self.clock_anchor_s, self.wall_anchor = self.clock_s, time.monotonic()
                break
        if publish_now and self.steps % self.publish_every:
            self.publish(self.sim.last_outputs)
        self.next_hold_publish_s = self.clock_s

    def publish(self, out):
        s, sim = self.sim.sim.state, self.sim.sim
        stamp = RosTime(nanoseconds=round(self.clock_s * 1e9)).to_msg()        # simulation time, as on /clock (whatever use_sim_time says)
        msg = AircraftState()
        msg.header.stamp, msg.header.frame_id = stamp, names.ODOM_FRAME
        msg.time_s = sim.time_s
        msg.u_m_s, msg.w_m_s, msg.theta_rad, msg.q_rad_s, msg.x_m, msg.h_m = (float(v) for v in s)
        msg.energy_j = sim.energy_j
        wind_x, wind_h = self.sim.wind_m_s
        u_air, w_air = air_relative_velocity_m_s(s[0], s[1], s[2], wind_x, wind_h)
        msg.airspeed_m_s = float(math.hypot(u_air, w_air))
        msg.ground_speed_m_s = float(math.hypot(s[0], s[1]))
        msg.wind_x_m_s, msg.wind_h_m_s = float(wind_x), float(wind_h)
        anchor = self.schedule.anchor_s
        msg.plan_time_s = -1.0 if anchor is None or self.last_setpoint_wall is None else float(sim.time_s - anchor)
        msg.alpha_rad, msg.lift_n = float(out.alpha_rad), float(out.lift_n)
        self.state_pub.publish(msg)
        rt = RotorTelemetry()
        rt.header.stamp, rt.header.frame_id = stamp, names.BODY_FRAME
        n = self.aircraft.lift_rotors_per_group
        for i, (name, count) in enumerate((("lift_front", n), ("lift_rear", n), ("cruise", 1))):
            setattr(rt, f"{name}_speed_rad_s", float(self.sim.speeds[i]))
            setattr(rt, f"{name}_thrust_n", float(out.rotor_thrust_n[i]))
            setattr(rt, f"{name}_torque_nm", float(out.rotor_torque_nm[i]))
            setattr(rt, f"{name}_power_w", float(out.rotor_power_w[i]))
            setattr(rt, f"{name}_group_power_w", float(count * out.rotor_power_w[i]))
        rt.elevator_rad = float(self.sim.elevator_rad)
        self.rotor_pub.publish(rt)
        od = Odometry()
        od.header.stamp, od.header.frame_id, od.child_frame_id = stamp, names.ODOM_FRAME, names.BODY_FRAME
        # REP-103: odom x forward, z up; base_link FLU, so nose-up pitch is about −y and the
        # body-FRD velocities (u, w) and rate q become (u, −w) and −q
        od.pose.pose.position.x, od.pose.pose.position.z = float(s[4]), float(s[5])
        od.pose.pose.orientation.y = float(-math.sin(s[2] / 2))
        od.pose.pose.orientation.w = float(math.cos(s[2] / 2))
        od.twist.twist.linear.x, od.twist.twist.linear.z = float(s[0]), float(-s[1])
        od.twist.twist.angular.y = float(-s[3])
        self.odom_pub.publish(od)

    @_locked
    def report(self):
        """Every task's status, once a second: timing, setpoints, and the stream against the clock."""
        budget = 1.0 / (self.rate_hz * self.rtf)
        new_overruns = self.overruns - self.reported_overruns
        self.reported_overruns = self.overruns
        self.diagnostics.set(
            "timing", OK if new_overruns == 0 else WARN,
            "timing" if new_overruns == 0 else f"{new_overruns} overruns in the last second",
            {"steps": self.steps, "step_cost_s": f"{self.step_cost_s:.6f}", "step_budget_s": f"{budget:.6f}",
             "overruns": self.overruns, "numeric_fallback_steps": self.sim.fallback_steps,
             "sim_time_s": f"{self.sim.sim.time_s:.3f}", "clock_s": f"{self.clock_s:.3f}",
             "setpoints_accepted": self.accepted, "setpoints_rejected": self.rejected}, publish=False)
        window, self.window = self.window, StreamWindow(self.clock_s)
        counts = {"setpoints_accepted": self.accepted, "setpoints_rejected": self.rejected}
        if window.rejections:
            self.diagnostics.set("setpoints", ERROR, f"{len(window.rejections)} rejected in the last second; "
                                 f"last: {window.rejections[-1]}", counts, publish=False)
        elif self.timed_out:
            self.diagnostics.set("setpoints", WARN, f"setpoint timeout: none for {self.timeout_s} s, holding last",
                                 counts, publish=False)
        elif self.last_setpoint_wall is None:
            self.diagnostics.set("setpoints", OK, "no stream: holding hover trim", counts, publish=False)
        else:
            self.diagnostics.set("setpoints", OK, "setpoints flowing", counts, publish=False)
        self.diagnostics.set(*window.stream_status(self.buffer_s * self.rtf, self.clock_s, self.rtf), publish=False)
        self.diagnostics.publish_all()



def main(args=None):
    run_node(SimNode, "evtol-sim-node", threads=1, args=args)


if __name__ == "__main__":
    main()
