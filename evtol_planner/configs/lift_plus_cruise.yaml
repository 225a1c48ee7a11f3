# The default aircraft: the paper's lift-plus-cruise air taxi (same mass, wing, rotor sizes and
# limits as lift_plus_cruise_paper_code.yaml) with a real airfoil: a NACA 4412 polar over
# -180..180 deg from NeuralFoil at Re 1.5e6 blended to flat-plate/Viterna post-stall
# (configs/airfoils/make_naca4412_polar.py), and blade twists that suit it. Sources: docs/model.md.
name: lift_plus_cruise
mass_kg: 3724                    # Table 1
pitch_inertia_kg_m2: 1000        # code placeholder (NASA GUAM: ~12,900)
gravity_m_s2: 9.81               # code
wing:
  area_m2: 39                    # Table 1
  aspect_ratio: 11.2             # Table 1
  oswald_efficiency: 0.8         # Table 1
  zero_lift_drag_coefficient: 0.0151   # Table 1
  lift_slope_per_rad: 5.260580137288861  # Helmbold's finite wing 2πA/(2 + √(A² + 4)) at A = 11.2
                                 # (Helmbold 1942, the low-aspect-ratio lifting line; Anderson,
                                 # Fundamentals of Aerodynamics, §5.3);
                                 # Table 1's 2π is the section's slope (the paper-code config keeps it)
  incidence_rad: 0.1             # code (aefs)
rotor_flow: axial                # "edgewise": in-plane flow and H-forces in the numeric model (model/edgewise.py),
                                 # the planner's 2-D maps (model/rotor_map_2d.py) and the simulator's azimuthal
                                 # step (evtol_planner/sim/edgewise_kernel.py): lift_plus_cruise_edgewise.yaml (docs/model.md)
lift_rotors_per_group: 4         # eqs 20-21
front_arm_m: 1.0                 # code placeholder (NDARC: ~2.1-2.3 m)
rear_arm_m: 1.0
lift_rotor:
  blades: 2                      # code
  radius_m: 1.6                  # code: rotor_diameter=3.2 (the paper's "radius 3.2 m")
  hub_radius_m: 0.32             # code: 0.2 R
  num_stations: 16               # hub and tip included (the zero-load ends), 14 evaluated
  spacing: cosine                # clustered at hub and tip; with the cosine quadrature hover
                                 # thrust and power are within 0.1 % of converged (docs/model.md)
  chord_m: [0.30, 0.20]          # code: root, tip, linear
  twist_deg: [30, 10]            # suits the NACA 4412 polar (docs/model.md)
  airfoil: {type: table_file, path: airfoils/naca4412_re1p5e6.csv}
  tip_loss: prandtl
  hub_loss: prandtl
  integration: cosine
cruise_rotor:
  blades: 6                      # code
  radius_m: 1.425                # code: rotor_diameter=2.85
  hub_radius_m: 0.285
  num_stations: 16
  spacing: cosine
  chord_m: [0.30, 0.20]
  twist_deg: [50, 20]                # suits the NACA 4412 polar (docs/model.md)
  airfoil: {type: table_file, path: airfoils/naca4412_re1p5e6.csv}
  tip_loss: prandtl
  hub_loss: prandtl
  integration: cosine
powertrain:                      # shaft → battery power (model/powertrain.py); the plan minimizes battery energy
  motor_efficiency: 0.95         # assumed: a permanent-magnet motor near its design point
  inverter_efficiency: 0.98      # assumed: a SiC inverter
  battery:                       # Rint model of the pack
    open_circuit_voltage_v: 800  # assumed: 222 cells of 3.6 V in series
    internal_resistance_ohm: 0.05  # assumed: 222s50p (200 kWh) of 11 mΩ high-power 21700 cells: 222 × 0.011 / 50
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
  control_points: 8              # spline size of a plan; larger N: docs/model.md "Control refinement"
