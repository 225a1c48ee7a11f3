"""The simulator: RK4 over the full model (the compiled BEM kernels, axial and edgewise), the
setpoint schedule it flies, and the disturbances (wind, gusts, turbulence). Pure: the ROS sim node
(sim_node/) and the fast-mode closed loop step the same object."""
