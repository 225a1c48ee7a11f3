# 3-DOF longitudinal state of the aircraft (body axes x forward, z down; altitude up).
std_msgs/Header header
float64 time_s          # simulation time since reset
float64 u_m_s           # body x velocity
float64 w_m_s           # body z velocity (down positive)
float64 theta_rad       # pitch angle
float64 q_rad_s         # pitch rate
float64 x_m             # earth-frame horizontal position
float64 h_m             # altitude, up positive
float64 energy_j        # energy drawn by all rotors since reset
float64 airspeed_m_s
float64 alpha_rad       # angle of attack atan2(w, u)
float64 lift_n          # wing lift
