"""Compiled RK4 steps of the edgewise physics (rotors resolved over azimuth), for real time.

The model is ``model.symbolic.edgewise_node_function`` in its vectorized form (the one
definition, edgewise.py and eqs 1–6 with the H-forces; every blade element at once, the table
polar as its own pieces found by index: exact). Each annulus has two unknowns z = (v, u_θ) and
two balances f(z), independent of every other annulus. Two ways to fly them:

- **Dynamic inflow** (the simulator's default): z are states, each annulus's air accelerated
  by its unbalanced loads with the apparent mass of Pitt & Peters's uniform mode
  (``edgewise.inflow_rates``), integrated with the rigid body in one RK4. The equilibrium is
  the quasi-steady model, each step is four model evaluations, and where a stalled inboard
  annulus has several solutions or none (a fold) the lag carries it across: a solution
  branch is chosen by the flow's history, as the air does.
- **Quasi-steady**: f(z) = 0 at every RK4 stage. Newton's Jacobian is 2 × 2 per station.
  Each stage starts from the previous stage's unknowns moved on by the last step's dz/dt,
  takes a fixed number of Newton steps (each no longer than half the section's speed scale,
  as the numeric Newton's) and evaluates the model there. The inflow is continued in time:
  near axial flow a stalled annulus can have several solutions, and the kernel stays on the
  one it is on, where the numeric model continues from the axial solution at every call
  below ``edgewise.WARM_START_MIN_ANGLE_RAD`` (docs/model.md). A step is accepted only when
  every solved station's normalized balance at every stage's end is below ``RESIDUAL_TOL``;
  the simulator otherwise retries with the careful kernel, then from the numeric model's
  inflow, then steps the numeric model.

A station whose ``solve`` entry is 0 keeps its unknowns (a stalled plate of the numeric
model: v = u_θ = 0, the blade elements alone).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from evtol_planner.model.aircraft import ModelOutputs
from evtol_planner.model.symbolic import edgewise_node_function

from evtol_planner.sim.kernel import CompiledStep

NEWTON_ITERATIONS = (2, 1, 1, 1)   # per stage; stage 1 starts from the last step's end at new Ω
CAREFUL_NEWTON_ITERATIONS = (4, 3, 3, 3)   # the retry of a step the fast kernel did not converge
CAREFUL_STEPS_AFTER_FAILURE = 16   # steps flown by the careful kernel alone after the fast one failed
RESIDUAL_TOL = 1e-8                # on the balances over their scale (the numeric Newton: 1e-10)
EDGEWISE_INFLOWS = ("dynamic", "quasi_steady")
STEP_INPUTS = ("y", "omega", "inflow", "inflow_rate", "solve", "h", "env", "elevator")
STEP_OUTPUTS = ("y_next", "inflow", "residual", "ydot", "power", "thrust", "torque", "h_force", "alpha", "lift",
                "inflow_rate")


def _node_at_symbols(aircraft):
    """The vectorized edgewise node (``symbolic.edgewise_node_function``) at fresh symbols:
    (stations n, (x, Ω, z, solve mask, env, δ_e), its outputs by name)."""
    node = edgewise_node_function(aircraft, environment=True, vectorized=True)
    n = node.size1_in("inflow") // 2
    p = ca.DM([aircraft.mass_kg, aircraft.lift_rotor.radius_m, aircraft.cruise_rotor.radius_m])
    x, om, z = ca.MX.sym("x", 6), ca.MX.sym("om", 3), ca.MX.sym("z", 2 * n)
    mask, env, de = ca.MX.sym("solve", n), ca.MX.sym("env", node.size1_in("env")), ca.MX.sym("elevator")
    return n, (x, om, z, mask, env, de), node(state=x, omega=om, inflow=z, p=p, elevator=de, env=env)


def _step_symbols(n, n_env):
    """A step's inputs, STEP_INPUTS in order."""
    return (ca.MX.sym("y", 7), ca.MX.sym("omega", 3), ca.MX.sym("inflow", 2 * n), ca.MX.sym("inflow_rate", 2 * n),
            ca.MX.sym("solve", n), ca.MX.sym("h"), ca.MX.sym("env", n_env), ca.MX.sym("elevator"))


def build_edgewise_step_function(aircraft, newton_iterations=NEWTON_ITERATIONS, careful=False) -> ca.Function:
    """(y = [state (6), energy], Ω (3), z = (v; u_θ) warm start, dz/dt estimate, solve mask
    (one per station), h, env (environment.VECTOR_FIELDS), δ_e) → (y_next, z at the last
    stage, max |normalized balance| over the solved stations and the stages' ends, ẏ, rotor
    power, thrust, torque and H-force (3 each), α, L, dz/dt over this step), ẏ…L at the step's
    start.

    The Jacobian (two forward differences, each one model evaluation) is taken at every Newton
    step of the first stage and its last one kept for the later stages (the chord method: they
    lie within h of it); ``careful`` (the retry) takes it at every Newton step."""
    n, (x, om, z, mask, env, de), out = _node_at_symbols(aircraft)
    f = out["residual"]
    balances = ca.Function("ew_balances", [x, om, z, env, de], [f])
    # the annuli are independent: J is 2 × 2 per station, and two forward differences (every
    # v at once, every u_θ at once) give its four diagonals, as the numeric Newton has them
    h_v, h_t = 1e-6 * (ca.fabs(z[:n]) + 1.0), 1e-6 * (ca.fabs(z[n:]) + 1.0)
    f_v = balances(x, om, z + ca.vertcat(h_v, ca.DM.zeros(n)), env, de)
    f_t = balances(x, om, z + ca.vertcat(ca.DM.zeros(n), h_t), env, de)
    jac = ca.vertcat((f_v[:n] - f[:n]) / h_v, (f_t[:n] - f[:n]) / h_t, (f_v[n:] - f[n:]) / h_v, (f_t[n:] - f[n:]) / h_t)
    given = ca.MX.sym("jacobian", 4 * n)

    def update(jacobian):
        a, b, c, d = (jacobian[k * n:(k + 1) * n] for k in range(4))
        det = a * d - b * c
        det = ca.if_else(ca.fabs(det) < 1e-300, 1e-300, det)
        f1, f2 = f[:n], f[n:]
        dv, dt = -(d * f1 - b * f2) / det, -(a * f2 - c * f1) / det
        # the balances are over (V_tip² + V_x² + V_e²)c: a step no longer than half that speed
        length = ca.sqrt(dv**2 + dt**2)
        lam = mask * ca.fmin(1.0, 0.5 * out["speed_scale"] / ca.fmax(length, 1e-300))
        return z + ca.vertcat(lam * dv, lam * dt)
    # Newton with the Jacobian at its own point (and that Jacobian); the chord step with a given one
    newton = ca.Function("ew_newton", [x, om, z, mask, env, de], [update(jac), jac])
    chord = ca.Function("ew_chord", [x, om, z, given, mask, env, de], [update(given)])
    solved = ca.vertcat(mask, mask)
    model = ca.Function("ew_model", [x, om, z, mask, env, de],
                        [ca.vertcat(out["xdot"], out["total_power"]), ca.mmax(solved * ca.fabs(f)), out["power"],
                         out["thrust"], out["torque"], out["h_force"], out["alpha"], out["lift"]])
    y, omega, z0, rate, solve, h, en, delta = _step_symbols(n, env.size1())
    iterations = (newton_iterations,) * 4 if isinstance(newton_iterations, int) else tuple(newton_iterations)
    jacobians = []

    def stage(y_stage, z_start, index):
        z_k = z_start
        for _ in range(iterations[index]):
            if careful or index == 0:
                z_k, jac_k = newton(y_stage[:6], omega, z_k, solve, en, delta)
                jacobians.append(jac_k)
            else:
                z_k = chord(y_stage[:6], omega, z_k, jacobians[-1], solve, en, delta)
        k, r, *loads = model(y_stage[:6], omega, z_k, solve, en, delta)
        return z_k, k, r, loads

    z1, k1, r1, loads = stage(y, z0, 0)
    z2, k2, r2, _ = stage(y + h / 2 * k1, z1 + h / 2 * rate, 1)
    z3, k3, r3, _ = stage(y + h / 2 * k2, z2, 2)
    z4, k4, r4, _ = stage(y + h * k3, z3 + h / 2 * rate, 3)
    y_next = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    worst = ca.fmax(ca.fmax(r1, r2), ca.fmax(r3, r4))
    return ca.Function("ew_step", [y, omega, z0, rate, solve, h, en, delta],
                       [y_next, z4, worst, k1, *loads, (z4 - z1) / h])


def build_dynamic_inflow_step_function(aircraft) -> ca.Function:
    """The same inputs and outputs as ``build_edgewise_step_function``, with the annulus
    unknowns z as states of the dynamic inflow (``edgewise.inflow_rates``: each annulus's air
    accelerated by its unbalanced loads) in one RK4 over (y, z); ``inflow_rate`` is unused.
    ``residual`` is the largest normalized balance at the step's start over the solved
    stations: how far the inflow lags its quasi-steady solution. No Newton, so every step is
    four model evaluations and always taken; the lags' time constants along the nominal
    transition are 6–310 ms, against the 5 ms step (RK4 is stable to 2.78/|λ|)."""
    n, (x, om, z, mask, env, de), out = _node_at_symbols(aircraft)
    solved = ca.vertcat(mask, mask)
    model = ca.Function("ewd_model", [x, om, z, mask, env, de],
                        [ca.vertcat(out["xdot"], out["total_power"]), solved * out["inflow_rate"],
                         ca.mmax(solved * ca.fabs(out["residual"])), out["power"], out["thrust"], out["torque"],
                         out["h_force"], out["alpha"], out["lift"]])
    y, omega, z0, rate, solve, h, en, delta = _step_symbols(n, env.size1())

    def f(y_k, z_k):
        return model(y_k[:6], omega, z_k, solve, en, delta)

    k1, l1, residual, *loads = f(y, z0)
    k2, l2, *_ = f(y + h / 2 * k1, z0 + h / 2 * l1)
    k3, l3, *_ = f(y + h / 2 * k2, z0 + h / 2 * l2)
    k4, l4, *_ = f(y + h * k3, z0 + h * l3)
    y_next = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    z_next = z0 + h / 6 * (l1 + 2 * l2 + 2 * l3 + l4)
    return ca.Function("ewd_step", [y, omega, z0, rate, solve, h, en, delta],
                       [y_next, z_next, residual, k1, *loads, l1])


class EdgewiseStepKernel(CompiledStep):
    """The compiled edgewise step on flat buffers (``kernel.CompiledStep``); ``dynamic``: the
    dynamic inflow's (``build_dynamic_inflow_step_function``)."""

    def __init__(self, aircraft, newton_iterations=NEWTON_ITERATIONS, careful=False, dynamic=False):
        if dynamic:
            fn, tag = build_dynamic_inflow_step_function(aircraft), "dyn"
        else:
            fn = build_edgewise_step_function(aircraft, newton_iterations, careful)
            tag = "n" + "".join(map(str, np.atleast_1d(newton_iterations))) + ("c" if careful else "")
        self.n_inflow = fn.size1_in(2)
        super().__init__(fn, STEP_INPUTS, STEP_OUTPUTS, f"ew_step_{aircraft.name}_{self.n_inflow}_{tag}")


class EdgewiseStepper:
    """The simulator's compiled steps in edgewise flow and what they carry from one step to the
    next: the annulus unknowns z, dz/dt and the solve mask. ``inflow``: "dynamic" (the
    dynamic inflow's kernel, every step taken unless it is not finite) or "quasi_steady"
    (``step`` tries the fast kernel, then the careful one: a Jacobian at every Newton step,
    more of them). ``step`` gives None when no kernel's step was accepted (the simulator then
    re-seeds from the numeric inflow, ``seed``)."""

    def __init__(self, aircraft, inflow="dynamic"):
        self.dynamic = inflow == "dynamic"      # EDGEWISE_INFLOWS, checked by the Simulator
        if self.dynamic:
            self.fast = self.careful = EdgewiseStepKernel(aircraft, dynamic=True)
        else:
            self.fast = EdgewiseStepKernel(aircraft)
            self.careful = EdgewiseStepKernel(aircraft, CAREFUL_NEWTON_ITERATIONS, careful=True)
        self.n_lift = aircraft.lift_rotor.num_evaluated
        self.z = None
        self.retried_steps = 0
        self.careful_left = 0

    def seed(self, inflow):
        """Starts from a numeric solution's inflow (ModelOutputs.phi_rad in edgewise flow)."""
        self.z = inflow_vector(inflow)
        n = len(self.z) // 2
        self.solve = ((self.z[:n] != 0) | (self.z[n:] != 0)).astype(float)   # plates stay plates
        self.rate = np.zeros_like(self.z)

    def step(self, y, omega, step_s, env, elevator_rad):
        """One RK4 step from y: the kernel's outputs by name (a copy), or None. After the fast
        kernel failed, the careful one flies the next steps alone (a fold of an annulus's
        balances is near, where Newton converges slowly)."""
        kernels = (self.fast, self.careful)
        if self.dynamic:
            kernels = (self.fast,)
        elif self.careful_left > 0:
            self.careful_left -= 1
            kernels = kernels[1:]
        for kernel in kernels:
            inputs, si, so = kernel.inputs, kernel.in_slices, kernel.out_slices
            for name, value in (("y", y), ("omega", omega), ("inflow", self.z), ("inflow_rate", self.rate),
                                ("solve", self.solve), ("h", step_s), ("env", env), ("elevator", elevator_rad)):
                inputs[si[name]] = value
            out = kernel.run()
            if (self.dynamic or out[so["residual"]][0] < RESIDUAL_TOL) and np.isfinite(out).all():
                result = {name: out[sl].copy() for name, sl in so.items()}
                self.z, self.rate = result["inflow"], result["inflow_rate"]
                return result
            self.retried_steps += 1
            self.careful_left = CAREFUL_STEPS_AFTER_FAILURE
        return None

    def model_outputs(self, result) -> ModelOutputs:
        """ModelOutputs at the step's start from ``step``'s result."""
        ydot = result["ydot"]
        return ModelOutputs(derivative=ydot[:6], power_w=float(ydot[6]), rotor_power_w=result["power"],
                            rotor_thrust_n=result["thrust"], rotor_torque_nm=result["torque"],
                            alpha_rad=float(result["alpha"][0]), lift_n=float(result["lift"][0]),
                            phi_rad=inflow_structured(self.z, self.n_lift), rotor_h_force_n=result["h_force"])


def inflow_vector(inflow):
    """ModelOutputs.phi_rad in edgewise flow ((v, u_θ) of the lift pair (2, n) each, of the
    cruise rotor (n,) each) → the kernel's z = (v of every station; u_θ of every station)."""
    (v_lift, t_lift), (v_cruise, t_cruise) = inflow
    return np.concatenate([np.ravel(v_lift), np.ravel(v_cruise), np.ravel(t_lift), np.ravel(t_cruise)])


def inflow_structured(z, n_lift):
    """The kernel's z → ModelOutputs.phi_rad's edgewise layout (``inflow_vector``'s inverse)."""
    n = len(z) // 2
    v, t = z[:n], z[n:]
    return ((v[:2 * n_lift].reshape(2, n_lift), t[:2 * n_lift].reshape(2, n_lift)), (v[2 * n_lift:], t[2 * n_lift:]))
