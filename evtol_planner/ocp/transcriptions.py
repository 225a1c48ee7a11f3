"""The transcriptions of the dynamics: Hermite–Simpson and trapezoidal collocation (schemes
written as data) and the paper's explicit-midpoint march, behind one interface:

    evaluation_fractions(n)   τ of the model evaluation points for n intervals
    has_states                whether z holds states (collocation) or they follow from the controls
    build(setup) → BuiltNLP   the NLP, its constraints with bounds, and its outputs

Objective E = ∫ P dt (eq 24): the scheme's own quadrature (collocation), the midpoint rule
(the march); plus the regularization R of regularization.py.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..model.backend import CASADI
from ..model.dynamics import horizontal_speed_m_s
from ..model.pitch import tail_of
from .constraints import Constraints, final_speed_bounds_m_s, pitch_bounds_rad
from .layout import ELEVATOR_SCALE_RAD, SPEED_SCALE_RAD_S, STATE_SCALE, TIME_SCALE_S, Layout
from .regularization import ENERGY_SCALE_J
from .rotor_models import RotorMapModel
from .separable import SeparableNLP
from .splines import natural_spline_matrix


@dataclass(frozen=True)
class Setup:
    """What a transcription builds from."""

    aircraft: object
    layout: Layout
    intervals: int
    fractions: np.ndarray          # τ of the evaluation points
    rotor_model: RotorMapModel
    regularization: sp.csc_matrix  # H of ½ zᵀ H z


@dataclass
class BuiltNLP:
    nlp: dict                # nlpsol's x, p = [mass, R_lift, R_cruise, h_0], f, g
    options: dict            # nlpsol options (exact derivatives)
    constraints: Constraints
    outputs: object          # (z, p) → dict: energy_j, duration_s, controls (3 × N), and at the
    #                          plan's points fractions, states (K × 6), rotor_speeds, power (K × 3),
    #                          alpha, lift (K)
    keep_alive: object = None  # Python objects CasADi calls back into (callbacks, their owners)


class _Triplets:
    """Rows, columns and values of a sparse matrix, added one entry at a time."""

    def __init__(self):
        self.rows, self.cols, self.vals = [], [], []

    def add(self, row, col, value):
        self.rows.append(row), self.cols.append(col), self.vals.append(value)

    def matrix(self, shape):
        return sp.csc_matrix((self.vals, (self.rows, self.cols)), shape=shape)


# rows of the collocation point function's output y
Y_STEP, Y_ENERGY, Y_LIFT_POWER, Y_CRUISE_POWER, Y_SPEED = 0, 6, 7, 9, 10


def collocation_point_function(aircraft, node: ca.Function, elevator=False) -> ca.Function:
    """φ(w, p, q) = y, everything nonlinear the collocation needs at one point (the rest is
    linear in z and y, see separable.py): w = [X/σ_x (6), Ω/σ_Ω (3), δ/σ_δ (with ``elevator``), T/σ_T],
    p = [mass, R_lift, R_cruise, 1/n], q = the rotor model's point data;
    y = [T·ẋ/(2n)/σ_x (6), T·P_e/n/σ_E, P⁺_lift,f/P_max, P⁺_lift,r/P_max, P⁺_cruise/P_max, ẋ], P_e the
    power the objective integrates: from the battery with a powertrain, else the shaft power."""
    width = 10 + int(elevator)
    w, p, q = ca.SX.sym("w", width), ca.SX.sym("p", 4), ca.SX.sym("q", node.size1_in("q"))
    x = w[0:6] * ca.DM(STATE_SCALE)
    duration = w[width - 1] * TIME_SCALE_S
    delta = w[9] * ELEVATOR_SCALE_RAD if elevator else 0.0
    out = node(state=x, omega=w[6:9] * SPEED_SCALE_RAD_S, p=p[:3], q=q, elevator=delta)
    lim, upper = aircraft.limits, out["upper_power"]
    y = ca.vertcat(duration * out["xdot"] * p[3] / 2 / ca.DM(STATE_SCALE),
                   duration * out["electrical_power"] * p[3] / ENERGY_SCALE_J,
                   upper[0] / lim.lift_power_max_w, upper[1] / lim.lift_power_max_w, upper[2] / lim.cruise_power_max_w,
                   horizontal_speed_m_s(x[0], x[1], x[2], CASADI))
    return ca.Function("map_point", [w, p, q], [y], ["w", "p", "q"], ["y"])


def elevator_rows(g: Constraints, A: _Triplets, lay: Layout, aircraft, fractions):
    """The elevator's spline and rate rows, linear in z: δ(τ_k) = S c_δ, and its rate limit
    |dδ/dt| = |S' c_δ| / T ≤ δ̇_max at every point, as −∞ < S' c_δ − δ̇_max T ≤ 0 and
    0 ≤ S' c_δ + δ̇_max T < ∞ (S' the splines' τ-derivative)."""
    N, M = lay.control_points, lay.points
    S = natural_spline_matrix(N, fractions)
    dS = natural_spline_matrix(N, fractions, derivative=1)
    rate = tail_of(aircraft).elevator_rate_limit_rad_s
    r0 = g.add("elevator_spline", M, 0.0, 0.0)
    r1 = g.add("elevator_rate_upper", M, -np.inf, 0.0)
    r2 = g.add("elevator_rate_lower", M, 0.0, np.inf)
    duration = lay.slices["duration"].start
    for k in range(M):
        A.add(r0 + k, lay.index("elevator", 0, k), 1.0)
        for j in range(N):
            col = lay.index("elevator_controls", 0, j)
            A.add(r0 + k, col, -S[k, j])
            A.add(r1 + k, col, dS[k, j]), A.add(r2 + k, col, dS[k, j])
        # rows in units of z: c_δ = σ_δ z, T = σ_T z_T, divided through by σ_δ
        A.add(r1 + k, duration, -rate * TIME_SCALE_S / ELEVATOR_SCALE_RAD)
        A.add(r2 + k, duration, rate * TIME_SCALE_S / ELEVATOR_SCALE_RAD)


@dataclass(frozen=True)
class CollocationScheme:
    """A collocation scheme as data. ``defects``: per defect, (point offset within the
    interval, coefficient) lists on the states X and on y = h·ẋ/2 (h = T/n), whose sums vanish
    on the exact solution; ``weights``: the quadrature of ∫ f dt ≈ (T/n) Σ w_k f(τ_k)."""

    name: str
    points_per_interval: int
    defects: tuple
    interior_weights: tuple      # repeated per interval; the end points get half the first
    has_states = True

    def evaluation_fractions(self, n: int) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.points_per_interval * n + 1)

    def quadrature_weights(self, n: int) -> np.ndarray:
        w = np.append(np.tile(self.interior_weights, n), self.interior_weights[0] / 2)
        w[0] = self.interior_weights[0] / 2
        return w

    def build(self, setup: Setup) -> BuiltNLP:
        ac, lay, n = setup.aircraft, setup.layout, setup.intervals
        N, M, stride = lay.control_points, lay.points, self.points_per_interval
        point = collocation_point_function(ac, setup.rotor_model.node, lay.elevator)
        ny = point.size1_out(0)
        g, A, B = Constraints(), _Triplets(), _Triplets()
        r0 = g.add("dynamics", 6 * n * len(self.defects), 0.0, 0.0)
        for k in range(n):
            for d, (state_terms, y_terms) in enumerate(self.defects):
                for i in range(6):
                    r = r0 + 6 * (len(self.defects) * k + d) + i
                    for offset, coef in state_terms:
                        A.add(r, lay.index("states", i, stride * k + offset), coef)
                    for offset, coef in y_terms:
                        B.add(r, (stride * k + offset) * ny + Y_STEP + i, coef)
        S = natural_spline_matrix(N, setup.fractions)             # Ω(τ_k) = S c, scaled alike
        r0 = g.add("spline", 3 * M, 0.0, 0.0)
        for k in range(M):
            for i in range(3):
                A.add(r0 + 3 * k + i, lay.index("rotor_speeds", i, k), 1.0)
                for j in range(N):
                    A.add(r0 + 3 * k + i, lay.index("controls", i, j), -S[k, j])
        if lay.elevator:
            elevator_rows(g, A, lay, ac, setup.fractions)
        r0 = g.add("lift_power", 2 * M, 0.0, 1.0)
        r1 = g.add("cruise_power", M, 0.0, 1.0)
        for k in range(M):
            B.add(r0 + 2 * k, k * ny + Y_LIFT_POWER, 1.0), B.add(r0 + 2 * k + 1, k * ny + Y_LIFT_POWER + 1, 1.0)
            B.add(r1 + k, k * ny + Y_CRUISE_POWER, 1.0)
        B.add(g.add("final_speed", 1, lambda req: final_speed_bounds_m_s(req)[0], np.inf), (M - 1) * ny + Y_SPEED, 1.0)
        if lay.elevator:
            # q̇_f = 0: the plan ends trimmed in pitch (its y row is T q̇/(2n)/σ_q). Without a
            # tail it holds already: the stopped lift rotors leave no moment (M_a = 0)
            B.add(g.add("final_pitch_acceleration", 1, 0.0, 0.0), (M - 1) * ny + Y_STEP + 3, 1.0)
        quadrature = self.quadrature_weights(n)
        weights = np.zeros(ny * M)
        weights[Y_ENERGY::ny] = quadrature
        model = setup.rotor_model
        data = model.data.map(M)

        def point_data(z, p):
            """The maps' Taylor data at every point of z, held constant when differentiating
            (exact value, slope and curvature at the iterate itself: separable.py)."""
            v = lay.split(z)
            return data(v["states"], v["rotor_speeds"], ca.repmat(p[:3], 1, M))

        separable = SeparableNLP(point, lay.point_index(), lay.size, 4, A.matrix((g.size, lay.size)),
                                 B.matrix((g.size, ny * M)), weights,
                                 point_parameters=lambda p: ca.vertcat(p[:3], 1.0 / n),
                                 point_data=point_data, objective_hessian=setup.regularization)

        def outputs(z, p):
            z, p = np.asarray(z, dtype=float).ravel(), np.asarray(p, dtype=float).ravel()
            v = lay.split(z)
            elevator = np.zeros(M) if v["elevator"] is None else v["elevator"]
            params = np.tile(p[:3, None], (1, M))
            q = data(v["states"], v["rotor_speeds"], params)
            out = model.node.map(M)(state=v["states"], omega=v["rotor_speeds"], p=params, q=q,
                                    elevator=elevator[None, :])
            out = {k: np.asarray(val) for k, val in out.items()}
            return {"energy_j": float(v["duration"] / n * out["total_power"].ravel() @ quadrature),
                    "electrical_energy_j": float(v["duration"] / n * out["electrical_power"].ravel() @ quadrature),
                    "duration_s": float(v["duration"]), "controls": v["controls"], "fractions": setup.fractions,
                    "states": v["states"].T, "rotor_speeds": v["rotor_speeds"].T, "power": out["power"].T,
                    "alpha": out["alpha"].ravel(), "lift": out["lift"].ravel(),
                    "elevator_controls": v["elevator_controls"], "elevator": v["elevator"]}

        return BuiltNLP(separable.nlp, separable.options(), g, outputs, keep_alive=separable)


# Hermite–Simpson, separated form (offsets 0, 1, 2 = start, midpoint, end):
#   X_2 − X_0 − (y_0 + 4 y_1 + y_2)/3 = 0        Simpson, h/6 (ẋ_0 + 4ẋ_m + ẋ_1)
#   X_1 − (X_0 + X_2)/2 − (y_0 − y_2)/4 = 0      Hermite, h/8 (ẋ_0 − ẋ_1)
HERMITE_SIMPSON = CollocationScheme(
    "collocation", 2,
    (([(2, 1.0), (0, -1.0)], [(0, -1 / 3), (1, -4 / 3), (2, -1 / 3)]),
     ([(1, 1.0), (0, -0.5), (2, -0.5)], [(0, -0.25), (2, 0.25)])),
    (2 / 6, 4 / 6))                                # Simpson: 1/6, 4/6, 2/6, …, 4/6, 1/6
# trapezoidal: X_1 − X_0 − (y_0 + y_1) = 0, 2nd order, kept for comparison
TRAPEZOIDAL = CollocationScheme("trapezoidal", 1, (([(1, 1.0), (0, -1.0)], [(0, -1.0), (1, -1.0)]),), (1.0,))


class PaperMarch:
    """The paper's explicit-midpoint time march (states follow from the controls, as in Ozone),
    one SX graph differentiated whole by CasADi."""

    name = "paper"
    has_states = False

    def evaluation_fractions(self, n: int) -> np.ndarray:
        return np.linspace(0.0, 1.0, 2 * n + 1)        # nodes and the midpoint stages

    def build(self, setup: Setup) -> BuiltNLP:
        ac, lay, n = setup.aircraft, setup.layout, setup.intervals
        lim = ac.limits
        node = setup.rotor_model.spline_node
        z, p = ca.SX.sym("z", lay.size), ca.SX.sym("p", 4)
        v = lay.split(z)
        omega, duration = v["rotor_speeds"], v["duration"]
        S = ca.DM(natural_spline_matrix(lay.control_points, setup.fractions))
        dt, model_p = duration / n, p[:3]
        X = ca.vertcat(ac.mission.initial_speed_m_s, 0, 0, 0, 0, p[3])
        states, power, upper, alpha, lift, energy, electrical = [X], [], [], [], [], 0, 0
        for k in range(n):
            first = node(state=X, omega=omega[:, 2 * k], p=model_p)
            mid = node(state=X + dt / 2 * first["xdot"], omega=omega[:, 2 * k + 1], p=model_p)
            X = X + dt * mid["xdot"]
            energy = energy + dt * mid["total_power"]
            electrical = electrical + dt * mid["electrical_power"]
            power += [first["power"], mid["power"]]
            upper += [first["upper_power"], mid["upper_power"]]
            alpha.append(first["alpha"]), lift.append(first["lift"])
            states.append(X)
        last = node(state=X, omega=omega[:, 2 * n], p=model_p)
        power, upper = ca.horzcat(*power, last["power"]), ca.horzcat(*upper, last["upper_power"])
        alpha, lift = ca.horzcat(*alpha, last["alpha"]), ca.horzcat(*lift, last["lift"])
        X_nodes = ca.horzcat(*states)
        band = ac.mission.altitude_band_m
        g = Constraints()
        g.add("spline", 3 * lay.points, 0.0, 0.0, ca.vec(omega - ca.mtimes(v["controls"], S.T)) / SPEED_SCALE_RAD_S)
        g.add("lift_power", 2 * lay.points, 0.0, 1.0, ca.vec(upper[0:2, :]) / lim.lift_power_max_w)
        g.add("cruise_power", lay.points, 0.0, 1.0, upper[2, :].T / lim.cruise_power_max_w)
        g.add("pitch", n, *pitch_bounds_rad(ac), X_nodes[2, 1:].T)
        g.add("altitude_band", n, -band, band, X_nodes[5, 1:].T - p[3])
        g.add("final_altitude", 1, 0.0, 0.0, X[5] - p[3])
        g.add("final_speed", 1, lambda req: final_speed_bounds_m_s(req)[0], np.inf,
              horizontal_speed_m_s(X[0], X[1], X[2], CASADI))
        g.add("final_pitch_rate", 1, 0.0, 0.0, X[3])
        H = ca.DM(setup.regularization)
        nlp = {"x": z, "p": p, "f": electrical / ENERGY_SCALE_J + 0.5 * ca.dot(z, ca.mtimes(H, z)),
               "g": ca.vertcat(*g.expressions)}
        values = ca.Function("outputs", [z, p], [energy, duration, v["controls"], X_nodes, omega[:, ::2],
                                                 power[:, ::2], alpha, lift, electrical])
        fractions = np.linspace(0.0, 1.0, n + 1)           # the plan reports the march's nodes

        def outputs(z_num, p_num):
            e, T, c, x_nodes, om, pw, a, l, e_el = (np.asarray(val) for val in values(z_num, p_num))
            return {"energy_j": e.item(), "electrical_energy_j": e_el.item(), "duration_s": T.item(), "controls": c, "fractions": fractions,
                    "states": x_nodes.T, "rotor_speeds": om.T, "power": pw.T, "alpha": a.ravel(), "lift": l.ravel()}

        return BuiltNLP(nlp, {}, g, outputs)


TRANSCRIPTION_SCHEMES = {s.name: s for s in (HERMITE_SIMPSON, TRAPEZOIDAL, PaperMarch())}
