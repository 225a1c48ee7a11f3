"""A compiled RK4 step of the same physics, for real-time simulation.

The model is ``model.symbolic.bem_node_function`` (the one physics definition, eqs 1–6, 14–21).
Each RK4 stage solves the BEM inflow angles by Newton from the previous stage's angles (the
flow changes little within a step), clipped to (−π/2, π/2). A table polar enters as its own
cubic spline pieces around each station's current α (``LocalPiecesPolar``: exact, a few
multiply-adds instead of a spline search), so the whole step is arithmetic. The step (four
stages, their Newton updates and model evaluations) is generated as one C function and called
through ctypes with preallocated buffers: no CasADi virtual machine, no per-call conversions.

A step is accepted only when its final BEM residual is below ``RESIDUAL_TOL`` and every α the
polar was evaluated at lay inside its pieces; the simulator otherwise refreshes the pieces and
retries, then falls back to the bracketed numeric solve, so convergence never rests on Newton.
"""
from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np

from evtol_planner.model.airfoil import PIECE_ROWS, TablePolar
from evtol_planner.compiled import compiled_library
from evtol_planner.model.symbolic import bem_node_function, rotor_groups

NEWTON_ITERATIONS = (2, 1, 1, 1)   # per stage; stage 1 starts from the last step's end at new Ω
CAREFUL_NEWTON_ITERATIONS = 4   # the retry of a step the fast kernel did not converge
RESIDUAL_TOL = 1e-8          # normalized BEM residual (see model.symbolic.bem_node_function)
PHI_LIMIT = 0.5 * np.pi - 1e-6
STEP_INPUTS = ("y", "omega", "phi", "phi_rate", "h", "pieces", "env", "elevator")
STEP_OUTPUTS = ("y_next", "phi", "residual", "ydot", "power", "thrust", "torque", "alpha", "lift", "margin",
                "phi_rate", "phi_start")


def build_step_function(aircraft, newton_iterations=NEWTON_ITERATIONS) -> ca.Function:
    """(y = [state (6), energy], Ω (3), Φ warm start, dΦ/dt estimate, h, polar pieces, env:
    the simulated world over the step, environment.VECTOR_FIELDS, elevator δ_e) →
    (y_next, Φ, max |residual|, ẏ, rotor power (3), thrust (3), torque (3), α, L, piece margin,
    dΦ/dt over this step, Φ at the step's start), ẏ…L at the step's start; the margin is the
    smallest distance of any evaluated α inside its pieces (< 0: the pieces are stale)."""
    node = bem_node_function(aircraft, polar_pieces=True, environment=True)
    n_phi = node.size1_in("phi")
    p = ca.DM([aircraft.mass_kg, aircraft.lift_rotor.radius_m, aircraft.cruise_rotor.radius_m])
    x, om, phi = ca.SX.sym("x", 6), ca.SX.sym("om", 3), ca.SX.sym("phi", n_phi)
    pieces = ca.SX.sym("pieces", PIECE_ROWS * n_phi)
    env = ca.SX.sym("env", node.size1_in("env"))
    de = ca.SX.sym("elevator")
    out = node(state=x, omega=om, phi=phi, p=p, pieces=pieces, env=env, elevator=de)
    residual = out["residual"]
    slope = ca.diag(ca.jacobian(residual, phi))      # stations are independent: R'(φ) is diagonal
    slope = ca.if_else(ca.fabs(slope) < 1e-12, 1e-12, slope)
    newton = ca.Function("sim_newton", [x, om, phi, pieces, env, de],
                         [ca.cse(ca.fmin(ca.fmax(phi - residual / slope, -PHI_LIMIT), PHI_LIMIT))])
    model = ca.Function("sim_model", [x, om, phi, pieces, env, de],
                        [ca.vertcat(out["xdot"], out["total_power"]), ca.mmax(ca.fabs(residual)), out["power"],
                         out["thrust"], out["torque"], out["alpha"], out["lift"]])
    margin = ca.Function("sim_margin", [phi, pieces], [_piece_margin(aircraft, phi, pieces, n_phi)])
    y, omega, phi0, h = ca.MX.sym("y", 7), ca.MX.sym("omega", 3), ca.MX.sym("phi", n_phi), ca.MX.sym("h")
    rate = ca.MX.sym("phi_rate", n_phi)
    pc = ca.MX.sym("pieces", PIECE_ROWS * n_phi)
    en = ca.MX.sym("env", node.size1_in("env"))
    delta = ca.MX.sym("elevator")
    margins = []

    iterations = (newton_iterations,) * 4 if isinstance(newton_iterations, int) else tuple(newton_iterations)

    def stage(y_stage, phi_start, index):
        phi_k = phi_start
        for _ in range(iterations[index]):
            margins.append(margin(phi_k, pc))
            phi_k = newton(y_stage[:6], omega, phi_k, pc, en, delta)
        margins.append(margin(phi_k, pc))
        return (phi_k, *model(y_stage[:6], omega, phi_k, pc, en, delta))

    # each stage starts from the angles of the stage before, moved on in time by the previous
    # step's dΦ/dt (stages 2 and 4 lie h/2 later): Newton then starts O(h²) from the root
    phi1, k1, r1, power, thrust, torque, alpha, lift = stage(y, phi0, 0)
    phi2, k2, r2, *_ = stage(y + h / 2 * k1, phi1 + h / 2 * rate, 1)
    phi3, k3, r3, *_ = stage(y + h / 2 * k2, phi2, 2)
    phi4, k4, r4, *_ = stage(y + h * k3, phi3 + h / 2 * rate, 3)
    y_next = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    worst = ca.fmax(ca.fmax(r1, r2), ca.fmax(r3, r4))
    smallest = margins[0]
    for m in margins[1:]:
        smallest = ca.fmin(smallest, m)
    return ca.Function("sim_step", [y, omega, phi0, rate, h, pc, en, delta],
                       [y_next, phi4, worst, k1, power, thrust, torque, alpha, lift, smallest, (phi4 - phi1) / h, phi1])


BATCH_INPUTS = ("y", "phi", "phi_rate", "omega", "h", "pieces", "env", "elevator")
BATCH_OUTPUTS = ("y_next", "phi", "phi_rate", "residual", "margin", "ydot", "power", "thrust", "torque",
                 "alpha", "lift")


def build_batch_function(step: ca.Function, steps: int) -> ca.Function:
    """``steps`` consecutive steps in one call (CasADi mapaccum: a loop in C), the rotor speeds
    and the environment given per step (3 × steps, 9 × steps); every output has one column per step, so the caller can accept
    the steps up to the first that did not converge; the elevator too, 1 × steps)."""
    y, omega, phi, rate, h, pc, en, de = (ca.MX.sym(n, step.size_in(i)) for i, n in enumerate(STEP_INPUTS))
    y_next, phi_next, residual, ydot, power, thrust, torque, alpha, lift, margin, rate_next, _ = step(
        y, omega, phi, rate, h, pc, en, de)
    reordered = ca.Function("sim_step_reordered", [y, phi, rate, omega, h, pc, en, de],
                            [y_next, phi_next, rate_next, residual, margin, ydot, power, thrust, torque, alpha, lift])
    batch = reordered.mapaccum("sim_batch_loop", steps, 3)
    y0, phi0, rate0, h1, pc1 = (ca.MX.sym(n, step.size_in(STEP_INPUTS.index(n))) for n in ("y", "phi", "phi_rate", "h", "pieces"))
    omegas = ca.MX.sym("omega", 3, steps)
    envs = ca.MX.sym("env", step.size1_in(STEP_INPUTS.index("env")), steps)
    elevators = ca.MX.sym("elevator", 1, steps)
    return ca.Function("sim_batch", [y0, phi0, rate0, omegas, h1, pc1, envs, elevators],
                       batch(y0, phi0, rate0, omegas, h1, pc1, envs, elevators))


def _piece_margin(aircraft, phi, pieces, n_phi):
    """Smallest margin of α = twist − Φ inside its pieces over the table-polar stations."""
    from evtol_planner.model.airfoil import LocalPiecesPolar
    from evtol_planner.model.backend import CASADI

    smallest = ca.SX(1.0)
    for rotor, rows in rotor_groups(aircraft):
        if not isinstance(rotor.airfoil, TablePolar):
            continue
        twist = ca.DM(rotor.normalized_stations()[2])
        data = tuple(pieces[j * n_phi:(j + 1) * n_phi][rows] for j in range(PIECE_ROWS))
        polar = LocalPiecesPolar(data, rotor.airfoil.alpha_range_rad)
        smallest = ca.fmin(smallest, ca.mmin(polar.margin(twist - phi[rows], CASADI)))
    return smallest


class _PieceSource:
    """The kernel's pieces input (PIECE_ROWS·nΦ) for inflow angles Φ (node order), with the
    table-polar station groups looked up once."""

    def __init__(self, aircraft, n_phi):
        self.n_phi = n_phi
        self.groups = [(rows, rotor.airfoil, rotor.normalized_stations()[2])
                       for rotor, rows in rotor_groups(aircraft) if isinstance(rotor.airfoil, TablePolar)]

    def __call__(self, phi):
        out = np.zeros((PIECE_ROWS, self.n_phi))
        for rows, polar, twist in self.groups:
            out[:, rows] = polar.local_pieces(twist - phi[rows])
        return out.ravel()


class CompiledStep:
    """A CasADi function called as compiled C through ctypes on preallocated buffers (a
    CasADi Function call from Python costs ~100 µs of conversions, more than the physics). All
    inputs live in one flat array ``inputs`` and all outputs in one flat array ``outputs``;
    ``in_slices`` and ``out_slices`` (by name) locate each. Without a C compiler the CasADi
    function itself is called (same results, slower)."""

    def __init__(self, fn: ca.Function, names_in, names_out, library_name: str):
        self.function = fn
        self.in_slices = _slices(names_in, [fn.nnz_in(i) for i in range(fn.n_in())])
        self.out_slices = _slices(names_out, [fn.nnz_out(i) for i in range(fn.n_out())])
        self.inputs = np.zeros(sum(fn.nnz_in(i) for i in range(fn.n_in())))
        self.outputs = np.zeros(sum(fn.nnz_out(i) for i in range(fn.n_out())))
        name = fn.name()
        library = compiled_library([fn], library_name)
        self._c = None
        if library is not None:
            self._lib = ctypes.CDLL(str(library))
            sizes = [ctypes.c_longlong() for _ in range(4)]
            getattr(self._lib, f"{name}_work")(*[ctypes.byref(v) for v in sizes])
            n_arg, n_res, n_iw, n_w = (max(1, v.value) for v in sizes)
            base_in, base_out = self.inputs.ctypes.data, self.outputs.ctypes.data
            arg = [base_in + 8 * sl.start for sl in self.in_slices.values()]
            res = [base_out + 8 * sl.start for sl in self.out_slices.values()]
            self._arg = (ctypes.c_void_p * n_arg)(*arg, *[None] * (n_arg - len(arg)))
            self._res = (ctypes.c_void_p * n_res)(*res, *[None] * (n_res - len(res)))
            self._iw = np.zeros(n_iw, dtype=np.int64)
            self._w = np.zeros(n_w)
            self._c = getattr(self._lib, name)
            self._c.restype = ctypes.c_int
            self._c_args = (self._arg, self._res, self._iw.ctypes.data_as(ctypes.c_void_p),
                            self._w.ctypes.data_as(ctypes.c_void_p), ctypes.c_int(0))

    def run(self):
        """One call on the current ``inputs``; returns ``outputs`` (overwritten by the next run)."""
        if self._c is not None:
            if self._c(*self._c_args) != 0:
                raise RuntimeError(f"compiled {self.function.name()} failed")
        else:
            args = [ca.reshape(ca.DM(self.inputs[sl]), self.function.size_in(i))
                    for i, sl in enumerate(self.in_slices.values())]
            self.outputs[:] = np.concatenate([np.asarray(v).ravel(order="F") for v in self.function(*args)])
        return self.outputs


class StepKernel(CompiledStep):
    """The compiled axial step (``build_step_function``; ``batch_steps``: that many steps per
    call, ``build_batch_function``) on flat buffers, with the polar pieces' source."""

    def __init__(self, aircraft, newton_iterations=NEWTON_ITERATIONS, batch_steps=None):
        step = build_step_function(aircraft, newton_iterations)
        fn = step if batch_steps is None else build_batch_function(step, batch_steps)
        names_in, names_out = (STEP_INPUTS, STEP_OUTPUTS) if batch_steps is None else (BATCH_INPUTS, BATCH_OUTPUTS)
        self.n_phi = step.size1_in(2)
        tag = "".join(map(str, np.atleast_1d(newton_iterations))) + (f"_b{batch_steps}" if batch_steps else "")
        super().__init__(fn, names_in, names_out, f"sim_step_{aircraft.name}_{self.n_phi}_n{tag}")
        self.pieces = _PieceSource(aircraft, self.n_phi)
        # the pieces array the input buffer holds (Simulator), held so that it stays alive: an
        # id() of a freed array can be reused by a new one, which would then never be copied in
        self.pieces_held = None

    def __call__(self, y, speeds, phi, phi_rate, step_s, pieces, env, elevator_rad=0.0):
        """Outputs split by STEP_OUTPUTS (views of the kernel's buffer: copy what you keep)."""
        for name, value in zip(STEP_INPUTS, (y, speeds, phi, phi_rate, step_s, pieces, env, elevator_rad)):
            self.inputs[self.in_slices[name]] = value
        out = self.run()
        return [out[sl] for sl in self.out_slices.values()]


def _slices(names, sizes):
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    return {name: slice(int(offsets[i]), int(offsets[i + 1])) for i, name in enumerate(names)}


def phi_vector(phi_rad):
    """ModelOutputs.phi_rad (lift pair (2, n), cruise (n,)) → the node's Φ order."""
    lift, cruise = phi_rad
    return np.concatenate([np.ravel(lift), np.ravel(cruise)])
