"""A second process for the interface tests: echoes setpoints as states, answers the
PlanTransition service and action (with feedback) without solving anything."""
import sys
import time

import rclpy
from rclpy.action import ActionServer
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from evtol_msgs.action import PlanTransition as PlanAction
from evtol_msgs.msg import AircraftState, RotorSpeedSetpoint
from evtol_msgs.srv import PlanTransition as PlanSrv


class Peer(Node):
    def __init__(self):
        super().__init__("peer")
        self.pub = self.create_publisher(AircraftState, "/peer/state", 10)
        self.create_subscription(RotorSpeedSetpoint, "/peer/setpoint", self.echo, 10)
        self.create_service(PlanSrv, "/peer/plan", self.on_plan)
        self.action = ActionServer(self, PlanAction, "/peer/plan_transition", self.on_goal)

    def echo(self, msg):
        out = AircraftState(u_m_s=msg.lift_front_rad_s, w_m_s=msg.lift_rear_rad_s, theta_rad=msg.cruise_rad_s)
        out.header = msg.header
        self.pub.publish(out)

    def on_plan(self, req, res):
        res.success, res.message = True, f"echo {req.final_speed_m_s}"
        res.plan.energy_j = 2.0 * req.final_speed_m_s
        return res

    def on_goal(self, handle):
        for i in range(3):
            handle.publish_feedback(PlanAction.Feedback(iteration=i, objective=10.0 - i, constraint_violation=0.1 / (i + 1)))
            time.sleep(0.05)
        handle.succeed()
        return PlanAction.Result(success=True, message=f"goal {handle.request.num_control_points}")


def main():
    rclpy.init()
    ex = MultiThreadedExecutor()
    ex.add_node(Peer())
    end = time.monotonic() + float(sys.argv[1] if len(sys.argv) > 1 else 60)
    while rclpy.ok() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
