# A minimum-energy transition: summary, time series at every transcription node,
# and the spline control points of the three rotor-speed controls (and of the elevator, with a tail:
# both elevator arrays are empty without one).
std_msgs/Header header
string status             # IPOPT return status, e.g. Solve_Succeeded
bool success
float64 energy_j
float64 duration_s
float64 start_time_s      # execution time at which this plan starts (a closed-loop re-plan: > 0)
float64 efficiency
float64 final_speed_m_s
float64 mass_kg
int32 iterations
float64 wall_time_s
string transcription
float64[] time_s
float64[] u_m_s
float64[] w_m_s
float64[] theta_rad
float64[] q_rad_s
float64[] x_m
float64[] h_m
float64[] alpha_rad
float64[] lift_n
float64[] lift_front_rad_s
float64[] lift_rear_rad_s
float64[] cruise_rad_s
float64[] lift_front_power_w
float64[] lift_rear_power_w
float64[] cruise_power_w
float64[] control_time_s
float64[] lift_front_control_points_rad_s
float64[] lift_rear_control_points_rad_s
float64[] cruise_control_points_rad_s
float64[] elevator_rad
float64[] elevator_control_points_rad
