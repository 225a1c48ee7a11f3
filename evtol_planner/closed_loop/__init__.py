"""The closed loop as a library: guidance (reference, re-plans, tracking law), the re-plan worker,
the fast-mode flight that steps the simulator directly, and the run summary. The planner node and
the Monte Carlo call the same objects, so ROS runs and fast-mode runs agree. No rclpy."""
