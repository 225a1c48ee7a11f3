# TU Delft "Beaver" propeller (4 blades, D = 0.237 m), the isolated propeller of
# Sinnige et al. 2019, "Wingtip-Mounted Propellers: Aerodynamic Analysis of Interaction Effects and
# Comparison with Conventional Layout", J. Aircraft 56(1); geometry of Sinnige & de Vries 2018,
# as tabulated in FLOWUnsteady's database (byuflowlab/FLOWUnsteady, database/rotors/beaver*.csv):
# r/R and c/R of beaver_chorddist.csv, the blade angle (23.9 deg at 0.75 R, the tested setting)
# of beaver_twistdist.csv interpolated linearly onto those stations.
# One polar for the whole blade: the XFOIL polar of its mid-blade section
# (beaver-sec5-ncrit6-Re146730-Ma0.csv there, which FLOWUnsteady uses over 0.25-0.8 R).
blades: 4
radius_m: 0.1185
hub_radius_m: 0.0175
r_m: [0.017844, 0.023700, 0.029666, 0.035633, 0.041489, 0.047455, 0.053311, 0.059278, 0.065244, 0.071100, 0.077066, 0.082922, 0.088889, 0.094855, 0.100711, 0.106678, 0.112534, 0.113859, 0.114964, 0.116180, 0.117285, 0.117948, 0.118500]
chord_m: [0.010006, 0.010471, 0.011663, 0.013116, 0.014511, 0.015964, 0.017388, 0.018550, 0.019218, 0.019451, 0.019364, 0.019015, 0.018463, 0.017707, 0.016777, 0.015586, 0.013958, 0.013319, 0.012331, 0.010733, 0.008030, 0.005793, 0.001185]
twist_deg: [45.380952, 43.699012, 39.871961, 36.812672, 35.067642, 33.868140, 32.675096, 31.055097, 29.162652, 27.476190, 26.044955, 24.920647, 23.898355, 22.974848, 22.086584, 21.336788, 20.668250, 20.572206, 20.467377, 20.364060, 20.281848, 20.257983, 20.238095]
airfoil: {type: table_file, path: beaver_sec5_re146730.csv}
tip_loss: prandtl
hub_loss: prandtl
integration: trapezoid
