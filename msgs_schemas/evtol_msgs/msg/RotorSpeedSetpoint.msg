# Commanded rotor speeds (one rotor of each group), rad/s, and the elevator.
std_msgs/Header header
float64 lift_front_rad_s
float64 lift_rear_rad_s
float64 cruise_rad_s
float64 plan_time_s      # time within the streamed plan (the sim applies it at that time after the stream's first setpoint); < 0: apply on arrival
float64 elevator_rad     # elevator deflection δ_e (trailing edge down +), rad; 0 for an aircraft without a tail
bool pitch_hold          # an aircraft with a tail: the sim's pitch augmentation holds the plan's pitch below (model/pitch_hold.py)
float64 pitch_ref_rad    # the plan's pitch θ at plan_time_s, rad (with pitch_hold)
float64 pitch_rate_ref_rad_s   # the plan's pitch rate q at plan_time_s, rad/s (with pitch_hold)
