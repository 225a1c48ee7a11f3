# APC Thin Electric 10x5 (UIUC propeller database, apce_10x5_geom.txt) as given in
# CCBlade.jl docs/src/tutorial.md: r/R, c/R, twist (deg); hub radius 0.10 R assumed there.
blades: 2
radius_m: 0.127
hub_radius_m: 0.012700000000000001
r_m: [0.019050, 0.025400, 0.031750, 0.038100, 0.044450, 0.050800, 0.057150, 0.063500, 0.069850, 0.076200, 0.082550, 0.088900, 0.095250, 0.101600, 0.107950, 0.114300, 0.120650, 0.127000]
chord_m: [0.016510, 0.018923, 0.021971, 0.024003, 0.025019, 0.025527, 0.025400, 0.024638, 0.023622, 0.022098, 0.020320, 0.018415, 0.016256, 0.014224, 0.012192, 0.010287, 0.007747, 0.005207]
twist_deg: [32.76, 37.19, 33.54, 29.25, 25.64, 22.54, 20.27, 18.46, 17.05, 15.97, 14.87, 14.09, 13.39, 12.84, 12.25, 11.37, 10.19, 8.99]
airfoil: {type: table_file, path: naca4412_ccblade.csv}
tip_loss: prandtl
hub_loss: prandtl
integration: trapezoid
