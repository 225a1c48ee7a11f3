# The planner node's parameters with their defaults (evtol-planner-node --ros-args
# --params-file planner.params.yaml). "/**/planner" matches the node in any namespace.
/**/planner:
  ros__parameters:
    config: ""                       # aircraft YAML ("" = the default aircraft); read-only
    setpoint_rate_hz: 50.0           # setpoints per second of plan time; read-only
    real_time_factor: 1.0            # plan s per wall s before the sim's clock is seen
    default_final_speed_m_s: 0.0     # 0 = the aircraft's mission
    default_intervals: 0             # collocation intervals (0 = 60)
    replan_rate_hz: 5.0              # closed loop: re-plans per second of plan time
    replan_max_iterations: 45        # closed loop: IPOPT iterations before a re-plan is late
