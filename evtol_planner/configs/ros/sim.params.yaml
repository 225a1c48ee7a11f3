# The sim node's parameters with their defaults (evtol-sim-node --ros-args --params-file
# sim.params.yaml); all are read at start (read-only). "/**/sim" matches any namespace.
/**/sim:
  ros__parameters:
    config: ""                       # aircraft YAML ("" = the default aircraft)
    physics_rate_hz: 200.0           # fixed RK4 step rate
    publish_rate_hz: 50.0            # telemetry per sim second (0 = every step), ≤ 200 per wall second
    real_time_factor: 1.0            # sim seconds per wall second
    publish_clock: true              # rosgraph_msgs/Clock on /clock
    setpoint_timeout_s: 0.5          # WARN when setpoints stop
    altitude_m: 0.0                  # initial altitude (0 = the aircraft's mission)
    setpoint_buffer_s: 0.05          # jitter buffer (wall s) after a stream's first setpoint
    edgewise_inflow: dynamic         # rotor_flow edgewise: dynamic or quasi_steady annulus inflow
    wind_x_m_s: 0.0                  # steady wind along the flight direction (a headwind is negative)
    wind_h_m_s: 0.0                  # steady wind, up
    gust_m_s: 0.0                    # 1-cosine gust amplitude
    gust_direction: vertical         # vertical or horizontal
    gust_start_s: 0.0
    gust_length_s: 2.0
    turbulence: none                 # none, light, moderate or severe (Dryden, MIL-HDBK-1797)
    seed: -1                         # turbulence seed (needed with turbulence)
    turbulence_airspeed_m_s: 25.0           # airspeed the Dryden scales assume
    mass_factor: 1.0
    thrust_factor: [1.0, 1.0, 1.0]   # per group: front, rear, cruise
    power_factor: [1.0, 1.0, 1.0]
