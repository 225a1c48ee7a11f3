# Loads of one rotor of each group and of the whole group (lift groups have 4 rotors), and the
# elevator flown (0 without a tail).
std_msgs/Header header
float64 lift_front_speed_rad_s
float64 lift_front_thrust_n
float64 lift_front_torque_nm
float64 lift_front_power_w
float64 lift_front_group_power_w
float64 lift_rear_speed_rad_s
float64 lift_rear_thrust_n
float64 lift_rear_torque_nm
float64 lift_rear_power_w
float64 lift_rear_group_power_w
float64 cruise_speed_rad_s
float64 cruise_thrust_n
float64 cruise_torque_nm
float64 cruise_power_w
float64 cruise_group_power_w
float64 elevator_rad
