# NASA lift-plus-cruise air taxi as in the paper's Table 1, with the values the paper omits taken
# from the paper's own public code (nichco/transitionopt: ode.py, bemv2/runbemv2.py,
# bemv2/phi_bracketed_search_group.py). For reproduction of the paper. Sources: docs/model.md.
name: lift_plus_cruise_paper_code
mass_kg: 3724                    # Table 1
pitch_inertia_kg_m2: 1000        # code placeholder (NASA GUAM: ~12,900)
gravity_m_s2: 9.81               # code
wing:
  area_m2: 39                    # Table 1
  aspect_ratio: 11.2             # Table 1
  oswald_efficiency: 0.8         # Table 1
  zero_lift_drag_coefficient: 0.0151   # Table 1
  lift_slope_per_rad: 6.283185307179586  # Table 1, 2π
  incidence_rad: 0.1             # code (aefs)
lift_rotors_per_group: 4         # eqs 20-21
front_arm_m: 1.0                 # code placeholder (NDARC: ~2.1-2.3 m)
rear_arm_m: 1.0
lift_rotor:
  blades: 2                      # code
  radius_m: 1.6                  # code: rotor_diameter=3.2 (the paper's "radius 3.2 m")
  hub_radius_m: 0.32             # code: 0.2 R
  num_stations: 30               # code
  chord_m: [0.30, 0.20]          # code: root, tip, linear
  twist_deg: [80, 20]            # code: root, tip, linear
  airfoil: {type: analytic, cl0: 0.0, cl_alpha_per_rad: 6.283185307179586, cd0: 0.005, cd1_per_rad: 0.0, cd2_per_rad2: 0.5}
  tip_loss: prandtl
  hub_loss: prandtl
  integration: trapezoid
cruise_rotor:
  blades: 6                      # code
  radius_m: 1.425                # code: rotor_diameter=2.85
  hub_radius_m: 0.285
  num_stations: 30
  chord_m: [0.30, 0.20]
  twist_deg: [80, 20]
  airfoil: {type: analytic, cl0: 0.0, cl_alpha_per_rad: 6.283185307179586, cd0: 0.005, cd1_per_rad: 0.0, cd2_per_rad2: 0.5}
  tip_loss: prandtl
  hub_loss: prandtl
  integration: trapezoid
limits:
  lift_power_max_w: 103652       # Table 3, per lift rotor
  cruise_power_max_w: 468300     # Table 3
  pitch_max_rad: 0.1             # Table 3
  rotor_speed_max_rad_s: 400
mission:
  initial_speed_m_s: 0.1         # section III.D
  altitude_m: 100                # section IV.A
  final_speed_m_s: 45            # Table 3
  altitude_band_m: 0.3           # code: 99.7 <= z <= 100.3 (a constant-altitude transition)
  control_points: 8              # section III.D: the paper's spline size (docs/reproduction.md compares at it)
