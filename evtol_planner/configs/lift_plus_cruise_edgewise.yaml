# The default aircraft (lift_plus_cruise.yaml) with its rotors in edgewise flow: the azimuthal
# BEM (model/edgewise.py) in the numeric model and the re-simulation, the edgewise rotor maps
# over (psi, chi) in the planner (model/rotor_map_2d.py; the first use on a machine tabulates
# them, ~9 min per rotor of one core spread over the machine's cores, with its progress on stderr), and the simulator's
# azimuthal step with the dynamic inflow (evtol_planner/sim/edgewise_kernel.py). docs/model.md.
base: lift_plus_cruise.yaml
name: lift_plus_cruise_edgewise
rotor_flow: edgewise
