# 3-DOF longitudinal state of the aircraft. header.frame_id is odom (REP-105: the local origin,
# x forward along the flight path, z up); u, w and q are in the body frame base_link_frd
# (x forward, z down: the paper's axes), so w is positive down.
std_msgs/Header header
float64 time_s          # flight time since start or reset (it stands still while the sim holds hover)
float64 u_m_s           # body x velocity
float64 w_m_s           # body z velocity (down positive)
float64 theta_rad       # pitch angle
float64 q_rad_s         # pitch rate
float64 x_m             # horizontal position in odom
float64 h_m             # altitude, up positive
float64 energy_j        # energy drawn by all rotors since reset
float64 airspeed_m_s    # speed relative to the air (wind removed)
float64 ground_speed_m_s
float64 wind_x_m_s      # odom frame, along the flight direction (a headwind is negative)
float64 wind_h_m_s      # odom frame, up
float64 plan_time_s     # time on the setpoint stream's plan axis (-1 before a stream)
float64 alpha_rad       # angle of attack of the air-relative velocity
float64 lift_n          # wing lift
