"""``sim`` node: a thin ROS 2 shell over sim_node.simulator (all physics lives in evtol_planner.model)."""
from __future__ import annotations

import json
import math
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from evtol_planner.ros_main import run_node, take_queued
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from std_srvs.srv import Trigger

from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint, RotorTelemetry
from evtol_msgs.srv import SetDisturbance
from evtol_planner.config import load_aircraft
from evtol_planner.model.wind import air_relative_velocity_m_s
from sim_node.disturbances import Disturbance, DisturbanceError
from evtol_planner import names
from sim_node.simulator import SetpointError, SetpointSchedule, Simulator, validate_elevator, validate_setpoint


LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
SETPOINT_DRAIN_MAX = 200    # setpoints taken per callback (~6 ms): a burst never starves the step timer


def _range(lo, hi, text):
    """Every sim parameter is read once, at start: read-only, so a later change is refused
    instead of silently ignored."""
    return ParameterDescriptor(description=text, read_only=True,
                               floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)])


class SimNode(Node):
    def __init__(self):
        super().__init__("sim")
        self.declare_parameter("config", "", ParameterDescriptor(description="aircraft YAML ('' = default)", read_only=True))
        self.declare_parameter("physics_rate_hz", 200.0, _range(1.0, 2000.0, "fixed RK4 step rate"))
        self.declare_parameter("publish_rate_hz", 0.0, _range(0.0, 2000.0, "state publish rate (0 = every step)"))
        self.declare_parameter("real_time_factor", 1.0, _range(0.01, 1000.0, "sim seconds per wall second"))
        self.declare_parameter("setpoint_timeout_s", 0.5, _range(0.01, 60.0, "report when setpoints stop"))
        self.declare_parameter("altitude_m", 0.0, _range(0.0, 5000.0, "initial altitude (0 = config)"))
        self.declare_parameter("setpoint_buffer_s", 0.05, _range(0.0, 5.0, "start this long after the first setpoint "
                                                                "so later ones are queued before they are due"))
        gp = lambda n: self.get_parameter(n).value
        disturbance = self._declare_disturbance()
        self.aircraft = load_aircraft(gp("config") or None)
        self.rate_hz = float(gp("physics_rate_hz"))
        self.rtf = float(gp("real_time_factor"))
        self.timeout_s = float(gp("setpoint_timeout_s"))
        self.buffer_s = float(gp("setpoint_buffer_s"))
        self.sim = Simulator(self.aircraft, 1.0 / self.rate_hz, gp("altitude_m") or None, disturbance=disturbance)
        publish_rate = float(gp("publish_rate_hz")) or self.rate_hz
        self.publish_every = max(1, round(self.rate_hz / publish_rate))
        self.state_pub = self.create_publisher(AircraftState, names.SIM_STATE, 100)
        self.rotor_pub = self.create_publisher(RotorTelemetry, names.SIM_ROTORS, 100)
        self.odom_pub = self.create_publisher(Odometry, names.SIM_ODOM, 100)
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 50)
        self.disturbance_pub = self.create_publisher(String, names.SIM_DISTURBANCE, LATCHED)
        self.create_service(SetDisturbance, names.SIM_SET_DISTURBANCE, self.on_set_disturbance)
        self.publish_disturbance()
        # KEEP_ALL: a burst of setpoints is queued, never overwritten unseen
        self.setpoint_sub = self.create_subscription(
            RotorSpeedSetpoint, names.ROTOR_SETPOINTS, self.on_setpoint,
            QoSProfile(depth=100, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
        self.create_service(Trigger, names.SIM_RESET, self.on_reset)
        self.schedule = SetpointSchedule()
        self.last_setpoint_wall = None
        self.timed_out = False
        self.rejected = 0
        self.accepted = 0
        self.steps = 0
        self.overruns = 0
        self.reported_overruns = 0
        self.step_cost_s = 0.0
        self.wall_start = time.monotonic()
        self.sim_start = 0.0
        self.create_timer(min(0.01, 1.0 / self.rate_hz), self.tick)
        self.create_timer(1.0, self.report)

    def _declare_disturbance(self) -> Disturbance:
        """The disturbance parameters (read at start; sim/set_disturbance changes them later).
        Bad values end the start with the field and its range (run_node prints one line)."""
        defaults = Disturbance()
        values = {}
        for name, default in defaults.to_dict().items():
            kind = {"gust_direction": "one of vertical, horizontal", "turbulence": "none, light, moderate or severe"}
            text = kind.get(name, "disturbance (sim_node/disturbances.py)")
            descriptor = ParameterDescriptor(description=text, read_only=True)
            values[name] = self.declare_parameter(name, default, descriptor).value
        try:
            return Disturbance.from_dict({k: (int(v) if k == "seed" else v) for k, v in values.items()})
        except DisturbanceError as exc:
            raise SystemExit(f"evtol-sim-node: error: {exc}")

    def publish_disturbance(self):
        self.disturbance_pub.publish(String(data=self.sim.disturbance.to_json()))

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
    def on_setpoint(self, msg: RotorSpeedSetpoint):
        """Takes this setpoint and every one already queued behind it (up to
        ``SETPOINT_DRAIN_MAX``, ros_main.take_queued): a burst costs one executor turn, not one
        per message (measured: ~500 setpoints/s before, ~4400/s after)."""
        self.take_setpoint(msg)
        for queued in take_queued(self.setpoint_sub, SETPOINT_DRAIN_MAX):
            self.take_setpoint(queued)

    def take_setpoint(self, msg: RotorSpeedSetpoint):
        try:
            speeds = validate_setpoint([msg.lift_front_rad_s, msg.lift_rear_rad_s, msg.cruise_rad_s],
                                       self.aircraft.limits.rotor_speed_max_rad_s)
            elevator = validate_elevator(msg.elevator_rad, self.aircraft)
            if not math.isfinite(msg.plan_time_s):
                raise SetpointError(f"field 'plan_time_s' = {msg.plan_time_s} is not finite")
        except SetpointError as exc:
            self.rejected += 1
            self.diagnose(DiagnosticStatus.ERROR, f"setpoint rejected: {exc}", {"rejected": self.rejected})
            return
        self.accepted += 1
        self.schedule.push(msg.plan_time_s, np.append(speeds, elevator), self.sim.sim.time_s)   # [Ω (3), δ_e]
        if self.last_setpoint_wall is None:
            first = self.schedule.due(self.sim.sim.time_s)                     # the stream's first
            self.sim.set_rotor_speeds(first[:3], first[3])
            # a jitter buffer: sim time runs this far behind the stream, so each setpoint has
            # arrived before it is due (delivery jitter would otherwise delay it by that much)
            self.sim_start, self.wall_start = self.sim.sim.time_s, time.monotonic() + self.buffer_s
        self.last_setpoint_wall = time.monotonic()
        if self.timed_out:
            self.timed_out = False
            self.diagnose(DiagnosticStatus.OK, "setpoints resumed", {})
        if msg.plan_time_s < 0 and self.rtf <= 1.0:
            # an on-arrival setpoint is flown now: the next step may run up to one step ahead
            # of the wall clock (the following tick then waits), so it does not wait for the
            # step clock (latency: processing only, not up to one physics period)
            self.tick(lead_s=self.sim.step_s)

    def on_reset(self, request, response):
        self.sim.reset()
        self.schedule.clear()
        self.wall_start, self.sim_start = time.monotonic(), 0.0
        self.last_setpoint_wall, self.timed_out = None, False
        response.success, response.message = True, "reset to the initial near-hover state"
        return response

    def tick(self, lead_s=0.0):
        now = time.monotonic()
        if (self.last_setpoint_wall is not None and not self.timed_out
                and now - self.last_setpoint_wall > self.timeout_s):
            self.timed_out = True
            self.diagnose(DiagnosticStatus.WARN, f"setpoint timeout: none for {self.timeout_s} s, holding last",
                          {"hold_lift_front_rad_s": self.sim.speeds[0]})
        if self.last_setpoint_wall is None:
            # idle until the first setpoint: the aircraft waits in its initial near-hover state
            self.sim_start, self.wall_start = self.sim.sim.time_s, now
            return
        target = self.sim_start + (now - self.wall_start) * self.rtf + lead_s
        budget_end = now + 0.05      # never block the executor for long
        h = self.sim.step_s
        while self.sim.sim.time_s + 1e-12 < target:
            # the steps due now, up to the next publish, flown in one batch (Simulator.step_many)
            due = max(1, int(math.ceil((target - self.sim.sim.time_s) / h - 1e-9)))
            n = min(due, self.publish_every - self.steps % self.publish_every)
            t0 = time.perf_counter()
            t_sim = self.sim.sim.time_s
            controls = []
            for i in range(n):
                s = self.schedule.due(t_sim + i * h)
                controls.append(np.append(self.sim.speeds, self.sim.elevator_rad) if s is None else s)
            controls = np.asarray(controls)
            self.sim.step_many(controls[:, :3], controls[:, 3])
            cost = (time.perf_counter() - t0) / n
            self.step_cost_s = 0.95 * self.step_cost_s + 0.05 * cost if self.steps else cost
            self.steps += n
            if self.steps % self.publish_every == 0:
                self.publish(self.sim.last_outputs)
            if time.monotonic() > budget_end:
                self.overruns += 1
                # fall behind gracefully: re-anchor sim time to the wall clock
                self.sim_start, self.wall_start = self.sim.sim.time_s, time.monotonic()
                break

    def publish(self, out):
        s, sim = self.sim.sim.state, self.sim.sim
        stamp = self.get_clock().now().to_msg()
        msg = AircraftState()
        msg.header.stamp, msg.header.frame_id = stamp, "earth"
        msg.time_s = sim.time_s
        msg.u_m_s, msg.w_m_s, msg.theta_rad, msg.q_rad_s, msg.x_m, msg.h_m = (float(v) for v in s)
        msg.energy_j = sim.energy_j
        wind_x, wind_h = self.sim.wind_m_s
        u_air, w_air = air_relative_velocity_m_s(s[0], s[1], s[2], wind_x, wind_h)
        msg.airspeed_m_s = float(math.hypot(u_air, w_air))
        msg.ground_speed_m_s = float(math.hypot(s[0], s[1]))
        msg.wind_x_m_s, msg.wind_h_m_s = float(wind_x), float(wind_h)
        anchor = self.schedule.anchor_s
        msg.plan_time_s = -1.0 if anchor is None else float(sim.time_s - anchor)
        msg.alpha_rad, msg.lift_n = float(out.alpha_rad), float(out.lift_n)
        self.state_pub.publish(msg)
        rt = RotorTelemetry()
        rt.header = msg.header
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
        od.header.stamp, od.header.frame_id, od.child_frame_id = stamp, "odom", "base_link"
        # ROS convention: x forward, z up (ENU-like); pitch up positive about −y in that frame
        od.pose.pose.position.x, od.pose.pose.position.z = float(s[4]), float(s[5])
        od.pose.pose.orientation.y = float(-math.sin(s[2] / 2))
        od.pose.pose.orientation.w = float(math.cos(s[2] / 2))
        od.twist.twist.linear.x, od.twist.twist.linear.z = float(s[0]), float(-s[1])
        od.twist.twist.angular.y = float(-s[3])
        self.odom_pub.publish(od)

    def diagnose(self, level, message, values):
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        # the node's name in its namespace ("sim", "ac1/sim"): several aircraft share /diagnostics
        st = DiagnosticStatus(level=level, name=self.get_fully_qualified_name().lstrip("/"), message=message,
                              hardware_id="evtol_sim")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.diag_pub.publish(arr)
        if level != DiagnosticStatus.OK:
            self.get_logger().warn(message)

    def report(self):
        budget = 1.0 / (self.rate_hz * self.rtf)
        new_overruns = self.overruns - self.reported_overruns
        self.reported_overruns = self.overruns
        self.diagnose(DiagnosticStatus.OK if new_overruns == 0 else DiagnosticStatus.WARN,
                      "timing" if new_overruns == 0 else f"timing: {new_overruns} overruns in the last second",
                      {"steps": self.steps, "step_cost_s": f"{self.step_cost_s:.6f}", "step_budget_s": f"{budget:.6f}",
                       "overruns": self.overruns, "numeric_fallback_steps": self.sim.fallback_steps, "sim_time_s": f"{self.sim.sim.time_s:.3f}",
                       "setpoints_accepted": self.accepted, "setpoints_rejected": self.rejected})


def main(args=None):
    run_node(SimNode, "evtol-sim-node", threads=1, args=args)


if __name__ == "__main__":
    main()
