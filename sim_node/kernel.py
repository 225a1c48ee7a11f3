"""A compiled RK4 step of the same physics, for real-time simulation.

The model is the optimizer's CasADi node function (the one physics definition, eqs 1–6, 14–21).
Each RK4 stage solves the BEM inflow angles by Newton from the previous stage's angles (the
flow changes little within a step), clipped to (−π/2, π/2); the compiled pieces are one Newton
update and one model evaluation, chained by an MX function so only they run as C. A step whose
final BEM residual is not below ``RESIDUAL_TOL`` (or is not finite) is reported, and the
simulator redoes it with the bracketed numeric solve, so convergence never rests on Newton.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from evtol_planner.ocp.compiled import compiled
from evtol_planner.ocp.problem import build_node_function

NEWTON_ITERATIONS = 3
RESIDUAL_TOL = 1e-8          # normalized BEM residual (see build_node_function)
PHI_LIMIT = 0.5 * np.pi - 1e-6


def build_step_function(aircraft, newton_iterations=NEWTON_ITERATIONS) -> ca.Function:
    """(y = [state (6), energy], Ω (3), Φ warm start, h) → (y_next, Φ, max |residual|,
    ẏ, rotor power (3), thrust (3), torque (3), α, L), the last five at the step's start."""
    node = build_node_function(aircraft)
    n_phi = node.size1_in(2)
    p = ca.DM([aircraft.mass_kg, aircraft.lift_rotor.radius_m, aircraft.cruise_rotor.radius_m])
    x, om, phi = ca.SX.sym("x", 6), ca.SX.sym("om", 3), ca.SX.sym("phi", n_phi)
    xdot, power, residual, alpha, lift, thrust, torque, total = node(x, om, phi, p)
    slope = ca.diag(ca.jacobian(residual, phi))      # stations are independent: R'(φ) is diagonal
    slope = ca.if_else(ca.fabs(slope) < 1e-12, 1e-12, slope)
    newton = ca.Function("sim_newton", [x, om, phi], [ca.fmin(ca.fmax(phi - residual / slope, -PHI_LIMIT), PHI_LIMIT)])
    model = ca.Function("sim_model", [x, om, phi],
                        [ca.vertcat(xdot, total), ca.mmax(ca.fabs(residual)), power, thrust, torque, alpha, lift])
    newton, model = compiled([newton, model], f"sim_{aircraft.name}_{n_phi}")

    y, omega, phi0, h = ca.MX.sym("y", 7), ca.MX.sym("omega", 3), ca.MX.sym("phi", n_phi), ca.MX.sym("h")

    def stage(y_stage, phi_start):
        phi_k = phi_start
        for _ in range(newton_iterations):
            phi_k = newton(y_stage[:6], omega, phi_k)
        return (phi_k, *model(y_stage[:6], omega, phi_k))

    phi1, k1, r1, power, thrust, torque, alpha, lift = stage(y, phi0)
    phi2, k2, r2, *_ = stage(y + h / 2 * k1, phi1)
    phi3, k3, r3, *_ = stage(y + h / 2 * k2, phi2)
    phi4, k4, r4, *_ = stage(y + h * k3, phi3)
    y_next = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    worst = ca.fmax(ca.fmax(r1, r2), ca.fmax(r3, r4))
    return ca.Function("sim_step", [y, omega, phi0, h],
                       [y_next, phi4, worst, k1, power, thrust, torque, alpha, lift])


def phi_vector(phi_rad):
    """ModelOutputs.phi_rad (lift pair (2, n), cruise (n,)) → the node's Φ order."""
    lift, cruise = phi_rad
    return np.concatenate([np.ravel(lift), np.ravel(cruise)])
