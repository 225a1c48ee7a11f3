# NASA's lift+cruise aircraft as its public GUAM simulation builds it
# (nasa/Generic-Urban-Air-Mobility-GUAM, commit 794facc, vehicles/Lift+Cruise/AeroProp/SFunction/
# build_Lift_plus_Cruise.m, itself from the SACD NDARC model lift-cruiseTE6), converted to SI and
# placed relative to its centre of gravity: the CG and I_yy are the mass-weighted sums of every
# mass that script lists (docs/model.md, "GUAM configuration"). About 30 % of that mass is its
# "Ext" item, an estimated remainder at a notional place, so the CG carries that uncertainty.
# The rotor blades and airfoil are this project's default (GUAM scales an APC 10x4.7 map).
name: lift_plus_cruise_guam
mass_kg: 2653                    # GUAM build script: sum of its masses (181.79 slug)
pitch_inertia_kg_m2: 21833       # GUAM build script: point masses about the CG + the listed component I_yy
gravity_m_s2: 9.81
wing:
  area_m2: 20.62                 # GUAM: span 47.5 ft x mean of its chords [6.345, 3.0] ft
  aspect_ratio: 10.17            # GUAM: b^2 / S
  oswald_efficiency: 0.8         # paper Table 1 (GUAM builds drag by strips)
  zero_lift_drag_coefficient: 0.0151   # paper Table 1
  lift_slope_per_rad: 5.167      # Helmbold (1942) finite-wing slope 2πA/(2 + √(A² + 4)) at A = 10.17
  incidence_rad: 0.0             # GUAM: the wing has no incidence parameter
lift_rotors_per_group: 4         # GUAM: 8 lift rotors, 4 ahead of the CG, 4 behind
front_arm_m: 2.741               # GUAM: mean x of rotors 1-4 (-4.85 ft) - CG (-13.842 ft)
rear_arm_m: 1.566                # GUAM: CG - mean x of rotors 5-8 (-18.98 ft)
lift_rotor:
  blades: 2
  radius_m: 1.524                # GUAM: D = 10 ft
  hub_radius_m: 0.3048           # 0.2 R, as the default
  num_stations: 16
  chord_m: [0.30, 0.20]          # the default's blade
  twist_deg: [30, 10]
  airfoil: {type: table_file, path: airfoils/naca4412_re1p5e6.csv}
  tip_loss: prandtl
  hub_loss: prandtl
  integration: trapezoid
cruise_rotor:
  blades: 6
  radius_m: 1.3716               # GUAM: D = 9 ft (the pusher)
  hub_radius_m: 0.2743
  num_stations: 16
  chord_m: [0.30, 0.20]
  twist_deg: [50, 20]
  airfoil: {type: table_file, path: airfoils/naca4412_re1p5e6.csv}
  tip_loss: prandtl
  hub_loss: prandtl
  integration: trapezoid
balance:                         # body axes from the CG: x forward, z down (model/pitch.py)
  wing_position_m: [0.961, -1.188]       # GUAM: wing c/4 (-10.69, -8.5) ft
  wing_mean_chord_m: 1.424
  wing_pitching_moment_coefficient: 0.0  # GUAM evaluates the wing with its NACA 0015 (symmetric) table
  cruise_rotor_position_m: [-5.516, -0.971]   # GUAM: pusher hub (-31.94, -7.79) ft
  tail:
    area_m2: 2.304               # GUAM: span 10.333 ft x mean of its chords [3.0, 1.8] ft
    aspect_ratio: 4.305
    oswald_efficiency: 0.8
    zero_lift_drag_coefficient: 0.006    # NACA 0012 section minimum (Abbott & von Doenhoff, App. IV)
    lift_slope_per_rad: 4.009    # Helmbold at A = 4.305
    incidence_rad: 0.0
    position_m: [-4.651, -1.038] # GUAM: h. tail c/4 (-29.1, -8.01) ft
    elevator_effectiveness: 0.6  # GUAM alf_flaps.m: alpha + 0.6 delta
    elevator_limit_rad: 0.5236   # GUAM trim_helix.m: elevator within ±30 deg
    downwash_per_lift_coefficient: 0.0626   # 2 / (π A_wing), lifting-line far wake
    elevator_rate_limit_rad_s: 1.0   # 57 deg/s, this config's choice for the optimizer: GUAM setupActuators.m
                                     # rate-limits its elevator at 100 rad/s behind a 20 rad/s, ζ 0.7 actuator
limits:
  lift_power_max_w: 103652       # paper Table 3
  cruise_power_max_w: 468300     # paper Table 3
  pitch_max_rad: 0.2094          # GUAM trim_helix.m: pitch within ±12 deg
  rotor_speed_max_rad_s: 400
mission:
  initial_speed_m_s: 0.1
  altitude_m: 100
  final_speed_m_s: 50            # GUAM: lift rotors off above 94.8 kt = 48.8 m/s (trim_helix.m trans_end)
  altitude_band_m: 0.3
  control_points: 8              # the elevator makes larger splines slow: N = 16 is 2.0 % below N = 8 in E but
                                 # takes 17 s to solve against 5 s (docs/model.md "Control refinement")
