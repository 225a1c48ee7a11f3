"""Setpoint intake of the sim node: flood it with on-arrival setpoints and time how long until
its diagnostics report all of them accepted.

    .venv/bin/python benchmarks/setpoint_burst.py [COUNT]      (default 100000)

Starts its own sim node on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID
191 unless set). The rate printed is accepted setpoints per second of wall time, from the
first published to the last accepted (1 s resolution: the sim reports once a second).
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "191")
BIN = Path(sys.executable).parent


def main():
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from evtol_msgs.msg import RotorSpeedSetpoint

    count = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    sim = subprocess.Popen([str(BIN / "evtol-sim-node")], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node("burst_peer")
    report = {"accepted": 0, "values": None}

    def on_diagnostics(msg):
        for status in msg.status:
            if status.message.startswith("timing"):
                values = {kv.key: kv.value for kv in status.values}
                report.update(accepted=int(values["setpoints_accepted"]), values=values)

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
    pub = node.create_publisher(RotorSpeedSetpoint, "/planner/rotor_setpoints",
                                QoSProfile(depth=count + 1, history=HistoryPolicy.KEEP_LAST,
                                           reliability=ReliabilityPolicy.RELIABLE))
    try:
        end = time.monotonic() + 120
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        msg = RotorSpeedSetpoint(lift_front_rad_s=100.0, lift_rear_rad_s=100.0, cruise_rad_s=50.0, plan_time_s=-1.0)
        pub.publish(msg)
        settle = time.monotonic() + 2
        while time.monotonic() < settle:
            rclpy.spin_once(node, timeout_sec=0.05)
        t0 = time.monotonic()
        for _ in range(count):
            pub.publish(msg)
        publish_s = time.monotonic() - t0
        while report["accepted"] < count + 1 and time.monotonic() - t0 < 600:
            rclpy.spin_once(node, timeout_sec=0.05)
        wall = time.monotonic() - t0
        print(f"published {count} setpoints in {publish_s:.2f} s; the sim had accepted {report['accepted']} "
              f"after {wall:.1f} s: {count / wall:.0f} setpoints/s")
        print(f"sim timing report: {report['values']}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sim.send_signal(signal.SIGINT)
        sim.wait(20)


if __name__ == "__main__":
    main()
