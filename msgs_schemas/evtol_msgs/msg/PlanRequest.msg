# Request fields shared by srv/PlanTransition and action/PlanTransition.
# A value of 0 means "use the configured default".
float64 final_speed_m_s
float64 altitude_m
int32 num_control_points
float64 lift_rotor_diameter_m
float64 cruise_rotor_diameter_m
float64 mass_kg
string transcription      # "collocation" (Hermite–Simpson, default when empty), "trapezoidal" or "paper"
bool execute              # stream the plan's setpoints once solved
