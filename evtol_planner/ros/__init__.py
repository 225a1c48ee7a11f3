"""The ROS 2 shell: the planner node and its setpoint stream, `evtol-planner run`, the recorder and
replay nodes, and the plumbing both nodes share (names, spin helpers, diagnostics, conversions). The
only package of evtol_planner that imports rclpy; everything it does is computed by the library."""
