"""20 plan requests in a row through the action: all succeed, the planner
process's memory stays within a stated bound, and a request repeated from the same warm start
takes exactly the same IPOPT iterations (no state leaks from one solve into the next; iteration
counts, not wall times, which are the machine's: benchmarks/plan.py measures those)."""
import os
import subprocess
import time
from pathlib import Path

import pytest

from helpers import PAPER_CODE_CONFIG, BIN, stop

pytestmark = pytest.mark.ros      # starts ROS nodes (the Makefile runs these alone)

CONFIG = PAPER_CODE_CONFIG
RSS_GROWTH_BOUND_MB = 100.0     # over 20 requests, after the first (which builds the problem)


def _rss_mb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS")


def test_twenty_requests_succeed_memory_bounded_and_repeat_exactly(tmp_path):
    import rclpy
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient

    from evtol_msgs.action import PlanTransition as A

    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    log = open(tmp_path / "planner.log", "w")
    proc = subprocess.Popen([str(BIN / "evtol-planner-node"), "--ros-args", "-p", f"config:={CONFIG}",
                             "-p", "default_intervals:=20"], stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node("load_client")
    action = ActionClient(node, A, "/planner/plan_transition")
    try:
        assert action.wait_for_server(timeout_sec=60)
        times, rss, iterations = [], [], []
        for k in range(20):
            goal = A.Goal(final_speed_m_s=45.0 + 0.1 * (k % 5))     # five targets, revisited
            t0 = time.monotonic()
            sent = action.send_goal_async(goal)
            rclpy.spin_until_future_complete(node, sent, timeout_sec=30)
            assert sent.done() and sent.result().accepted
            result = sent.result().get_result_async()
            rclpy.spin_until_future_complete(node, result, timeout_sec=300)
            assert result.done(), f"request {k} did not finish"
            res = result.result()
            assert res.status == GoalStatus.STATUS_SUCCEEDED and res.result.success, res.result.message
            times.append(time.monotonic() - t0)
            rss.append(_rss_mb(proc.pid))
            iterations.append(res.result.plan.iterations)
        growth = max(rss[1:]) - rss[0]
        print("solve wall times (s):", [round(t, 2) for t in times])
        print("planner RSS (MB):", [round(r) for r in rss], f"growth after the first {growth:.1f} MB")
        print("IPOPT iterations:", iterations)
        # measured 59 MB in two runs (the warm-start caches of the 5 targets); over the last ten
        # requests +3 MB and +20 MB (allocator noise on top of the caches)
        print(f"growth over the last ten requests: {rss[-1] - rss[9]:.1f} MB")
        assert growth < RSS_GROWTH_BOUND_MB
        # from request 6 on, request k solves the target of k − 5 warm-started from the optimum
        # of the same target as k − 6 did: the same solve
        assert iterations[6:] == iterations[1:15], iterations
        assert proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop(proc)
        log.close()
