"""Minimum-energy constant-altitude transition as an NLP (paper eqs 22–23, Table 3), solved by
IPOPT through CasADi.

Read in the order of the math:
  variables     spline control points c (3×N), transition time T, states X at the nodes
                (collocation only), and with the "lifted" rotor model the BEM inflow angles Φ
                at every station and model evaluation (the default "map" model evaluates each
                rotor from its map c_T(ψ), c_Q(ψ) instead, model/rotor_map.py);
  dynamics      Hermite–Simpson collocation defects (``collocation``, the default; see
                ``collocation_defects``), trapezoidal ones X_{k+1} − X_k − Δt/2 (f_k + f_{k+1}) = 0
                (``trapezoidal``), or the paper's explicit-midpoint time march (``paper``);
                lifted: BEM residual R(Φ) = 0 (eq 14) at every station and evaluation;
  constraints   0 ≤ P_lift ≤ P_lift,max per rotor, 0 ≤ P_cruise ≤ P_cruise,max (map: on the
                upper power P⁺ ≥ P, see ``build_map_node_function``), Ω ≥ 0,
                |θ| ≤ θ_max, h_f = h_0, ẋ_f ≥ V_f, q_f = 0, P_lift,f = 0, and the altitude
                band |h − h_0| ≤ Δh of the paper's code (without it the optimum dives and climbs
                back, trading height for energy: not a constant-altitude transition);
  objective     E = ∫ P dt (eq 24), trapezoidal (collocation) / midpoint (paper).
The problem is built once per structure (N, transcription, intervals); mass, rotor radii and
altitude are NLP parameters, the target speed and limits are bounds, so a new request is a
solve, not a rebuild.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..model.airfoil import PIECE_ROWS, AnalyticPolar, LocalPiecesPolar, TablePolar, TaylorPolar
from ..model.aircraft import Aircraft, evaluate_model, hover_trim
from ..model.atmosphere import density_kg_m3
from ..model.backend import CASADI
from ..model.bem import (PHI_EPS, propeller_root_cells, aerodynamic_speed_rad_s, inflow_residual, integrate_loads, rotor_loads,
                         solve_inflow_angle, station_geometry, station_loads)
from ..model.dynamics import (RotorForces, horizontal_speed_m_s, rotor_axial_speeds_m_s, state_derivative,
                              total_power_w, transition_efficiency)
from ..model.rotor_map import (advance_angle_rad, reference_speed_squared_m2_s2, rotor_map,
                               thrust_from_coefficient_n, torque_from_coefficient_nm)
from .separable import MemoizedNumeric, SeparableNLP
from .splines import knot_fractions, natural_spline_matrix

# collocation: Hermite–Simpson (separated form, 4th order); trapezoidal: 2nd order, kept for
# comparison; paper: the paper's explicit-midpoint march
TRANSCRIPTIONS = ("collocation", "trapezoidal", "paper")
DEFAULT_INTERVALS = {"collocation": 60, "trapezoidal": 60, "paper": 30}
COLLOCATION_SCHEMES = ("collocation", "trapezoidal")
# how the NLP evaluates the rotors: "map", the BEM reduced exactly to c_T(ψ), c_Q(ψ) per rotor
# (model/rotor_map.py: no inflow variables, the default), or "lifted", the inflow angle of every
# station an NLP variable with eq 14 as a constraint
ROTOR_MODELS = ("map", "lifted")
BEM_SLOPE_MIN = 0.05       # per rad, on the normalized residual R/√(V_tip² + V_x² + 1)
WARM_MAX_ITERATIONS = 300   # IPOPT iterations of a warm-started solve before it is given up
MAX_BRANCH_PASSES = 6      # re-solves that move the BEM inflow angles onto the canonical root
STATE_SCALE = np.array([50.0, 5.0, 0.1, 0.1, 500.0, 100.0])
SPEED_SCALE_RAD_S = 100.0
TIME_SCALE_S = 10.0
ENERGY_SCALE_J = 1e7
DURATION_BOUNDS_S = (2.0, 60.0)


class RequestError(ValueError):
    """A request field is out of range; the message names the field and the allowed range."""

    def __init__(self, field, value, allowed):
        self.field = field
        super().__init__(f"field '{field}' = {value!r} is outside the allowed range {allowed}")


@dataclass(frozen=True)
class PlanRequest:
    """What a user asks for. 0 / "" means "use the configured default"."""

    final_speed_m_s: float = 0.0
    altitude_m: float = 0.0
    num_control_points: int = 0
    lift_rotor_diameter_m: float = 0.0
    cruise_rotor_diameter_m: float = 0.0
    mass_kg: float = 0.0
    transcription: str = ""
    intervals: int = 0


REQUEST_RANGES = {
    "final_speed_m_s": (1.0, 200.0),
    "altitude_m": (0.0, 5000.0),
    "num_control_points": (4, 24),
    "lift_rotor_diameter_m": (1.0, 10.0),
    "cruise_rotor_diameter_m": (0.5, 10.0),
    "mass_kg": (300.0, 20000.0),
    "intervals": (10, 400),
}


def resolve_request(request: PlanRequest, aircraft: Aircraft, rotor_model: str = "map") -> PlanRequest:
    """Validates every field and fills the defaults; raises RequestError naming the field."""
    values = {}
    for name, (lo, hi) in REQUEST_RANGES.items():
        value = getattr(request, name)
        integer = isinstance(lo, int)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise RequestError(name, value, f"[{lo}, {hi}] (a number)")
        if integer and float(value) != int(value):
            raise RequestError(name, value, f"[{lo}, {hi}] (an integer)")
        if not math.isfinite(value) or value < 0:
            raise RequestError(name, value, f"0 (default) or [{lo}, {hi}]")
        if value != 0 and not lo <= value <= hi:
            raise RequestError(name, value, f"0 (default) or [{lo}, {hi}]")
        values[name] = int(value) if integer else float(value)
    transcription = request.transcription or "collocation"
    if transcription not in TRANSCRIPTIONS:
        raise RequestError("transcription", request.transcription, f"one of {list(TRANSCRIPTIONS)} or empty")
    if (transcription == "paper" and rotor_model == "lifted"
            and not all(isinstance(r.airfoil, AnalyticPolar) for r, _ in rotor_groups(aircraft))):
        # the lifted march is one symbolic graph differentiated whole; with a spline polar its
        # Hessian needs > 24 GB (measured: the process was killed by the OOM killer)
        raise RequestError("transcription", transcription,
                           f"'collocation' or 'trapezoidal' for aircraft '{aircraft.name}' with the lifted rotor "
                           "model: its 'paper' march needs analytic airfoil polars (the map model has no such limit)")
    return PlanRequest(
        final_speed_m_s=values["final_speed_m_s"] or aircraft.mission.final_speed_m_s,
        altitude_m=values["altitude_m"] or aircraft.mission.altitude_m,
        num_control_points=values["num_control_points"] or 8,
        lift_rotor_diameter_m=values["lift_rotor_diameter_m"] or 2 * aircraft.lift_rotor.radius_m,
        cruise_rotor_diameter_m=values["cruise_rotor_diameter_m"] or 2 * aircraft.cruise_rotor.radius_m,
        mass_kg=values["mass_kg"] or aircraft.mass_kg,
        transcription=transcription,
        intervals=values["intervals"] or DEFAULT_INTERVALS[transcription],
    )


# ----------------------------------------------------------------------------------------------
# The model at one evaluation point, on the CasADi back end
# ----------------------------------------------------------------------------------------------
def rotor_groups(aircraft: Aircraft):
    """(rotor, slice of Φ rows) for front lift, rear lift and cruise rotors."""
    n_l, n_c = aircraft.lift_rotor.num_evaluated, aircraft.cruise_rotor.num_evaluated
    return ((aircraft.lift_rotor, slice(0, n_l)), (aircraft.lift_rotor, slice(n_l, 2 * n_l)),
            (aircraft.cruise_rotor, slice(2 * n_l, 2 * n_l + n_c)))


POLAR_DATA_ROWS = 7   # per station: α0, Cl, Cl', Cl'', Cd, Cd', Cd''


def build_node_function(aircraft: Aircraft, polar_data=False, polar_pieces=False) -> ca.Function:
    """(state, Ω[3], Φ, p=[mass, R_lift, R_cruise]) → (ẋ, P per rotor[3], normalized BEM
    residuals, α, L, T per rotor[3], Q per rotor[3], total power), as an SX function of one evaluation point
    (eqs 1–6, 14–21 on the CasADi back end; a table polar enters as a never-inlined spline call).
    With ``polar_data`` the polar is instead a 4th input, its Taylor data at every station
    (POLAR_DATA_ROWS × nΦ, see ``polar_taylor``). With ``polar_pieces`` a table polar is a 4th
    input of its exact local spline pieces (PIECE_ROWS × nΦ, ``TablePolar.local_pieces``; the
    simulator's kernel), analytic polars are kept as they are."""
    groups = rotor_groups(aircraft)
    n_phi = groups[-1][1].stop
    x = ca.SX.sym("state", 6)
    omega = ca.SX.sym("omega", 3)
    phi = ca.SX.sym("phi", n_phi)
    p = ca.SX.sym("p", 3)
    data = ca.SX.sym("polar", POLAR_DATA_ROWS * n_phi) if polar_data else None
    pieces = ca.SX.sym("pieces", PIECE_ROWS * n_phi) if polar_pieces else None
    rho = density_kg_m3(x[5], CASADI)
    axial = rotor_axial_speeds_m_s(x[0], x[1])
    radius = (p[1], p[1], p[2])
    thrusts, torques, powers, residuals = [], [], [], []
    for i, (rotor, rows) in enumerate(groups):
        if data is not None:
            d = [data[j * n_phi:(j + 1) * n_phi][rows] for j in range(POLAR_DATA_ROWS)]
            rotor = replace(rotor, airfoil=TaylorPolar(d[0], (d[1], d[2], d[3]), (d[4], d[5], d[6])))
        elif pieces is not None and isinstance(rotor.airfoil, TablePolar):
            d = tuple(pieces[j * n_phi:(j + 1) * n_phi][rows] for j in range(PIECE_ROWS))
            rotor = replace(rotor, airfoil=LocalPiecesPolar(d, rotor.airfoil.alpha_range_rad))
        geom = station_geometry(rotor, radius[i], column=True)
        vx, om, phi_g = axial[i], omega[i], phi[rows]
        tip_speed = aerodynamic_speed_rad_s(om, CASADI) * geom.r
        residual = inflow_residual(phi_g, om, vx, rotor, geom, CASADI)
        residuals.append(residual / ca.sqrt(tip_speed**2 + vx**2 + 1.0))
        dt, dq = station_loads(phi_g, om, vx, rho, rotor, geom, CASADI)
        thrust, torque = integrate_loads(dt, dq, geom, CASADI)
        thrusts.append(thrust)
        torques.append(torque)
        powers.append(torque * om)     # P = QΩ
    forces = RotorForces(*thrusts, *powers)
    xdot, extras = state_derivative(aircraft, [x[i] for i in range(6)], forces, mass_kg=p[0], ops=CASADI)
    extra = [data] if polar_data else [pieces] if polar_pieces else []
    outputs = [ca.vertcat(*xdot), ca.vertcat(*powers), ca.vertcat(*residuals), extras["alpha_rad"],
               extras["lift_n"], ca.vertcat(*thrusts), ca.vertcat(*torques), total_power_w(aircraft, forces)]
    if polar_pieces:
        # the residual and the loads each rebuild the section state (sin φ, the loss factor,
        # …): common-subexpression elimination shares them in the simulator's kernel (1 sin,
        # 2 acos per station instead of 8, 4). (Not for the optimizer: its derivative
        # functions built from the eliminated graph made IPOPT take 4× the iterations.)
        outputs = ca.cse(outputs)
    return ca.Function("node", [x, omega, phi, p] + extra, outputs,
                       ["state", "omega", "phi", "p"] + (["polar"] if polar_data else ["pieces"] if polar_pieces else []),
                       ["xdot", "power", "residual", "alpha", "lift", "thrust", "torque", "total_power"])


def polar_taylor(aircraft: Aircraft, phi):
    """Point data for the polar: (POLAR_DATA_ROWS·nΦ × M) MX of α0 = twist − Φ and the polar's
    value, slope and curvature there, for every station and evaluation point (one vectorized
    spline evaluation for the whole grid)."""
    rows_out = [[] for _ in range(POLAR_DATA_ROWS)]
    for rotor, rows in rotor_groups(aircraft):
        twist = ca.DM(rotor.normalized_stations()[2])
        block = phi[rows, :]
        alpha = ca.repmat(twist, 1, block.shape[1]) - block
        values = rotor.airfoil.taylor(ca.vec(alpha).T, CASADI)
        rows_out[0].append(alpha)
        for j, v in enumerate(values):
            rows_out[j + 1].append(ca.reshape(v, alpha.shape[0], alpha.shape[1]))
    return ca.vertcat(*[ca.vertcat(*r) for r in rows_out])


def polar_taylor_numeric(aircraft: Aircraft, phi: np.ndarray) -> np.ndarray:
    """``polar_taylor`` on numbers: (POLAR_DATA_ROWS·nΦ × M) from Φ (nΦ × M)."""
    rows_out = [[] for _ in range(POLAR_DATA_ROWS)]
    for rotor, rows in rotor_groups(aircraft):
        twist = rotor.normalized_stations()[2]
        alpha = np.asarray(twist)[:, None] - phi[rows, :]
        rows_out[0].append(alpha)
        for j, v in enumerate(rotor.airfoil.taylor_numeric(alpha)):
            rows_out[j + 1].append(v)
    return np.vstack([np.vstack(r) for r in rows_out])


def point_outputs(aircraft: Aircraft, x, duration, inv_intervals, xdot, total_power, power,
                  residual=None, slope=None):
    """y of a point function, in the row layout the collocation NLP reads (its Y_* offsets):
    [T·ẋ/(2n)/σ_x (6), T·P_total/n/σ_E, BEM residuals (lifted), P_lift,f/P_max, P_lift,r/P_max,
    P_cruise/P_max, horizontal speed, dR/dΦ per station (lifted)]."""
    lim = aircraft.limits
    rows = [duration * xdot * inv_intervals / 2 / ca.DM(STATE_SCALE),
            duration * total_power * inv_intervals / ENERGY_SCALE_J]
    rows += [residual] if residual is not None else []
    rows += [power[0] / lim.lift_power_max_w, power[1] / lim.lift_power_max_w, power[2] / lim.cruise_power_max_w,
             horizontal_speed_m_s(x[0], x[1], x[2], CASADI)]
    rows += [slope] if slope is not None else []
    return ca.vertcat(*rows)


def build_point_function(aircraft: Aircraft, node: ca.Function) -> ca.Function:
    """The collocation NLP's point function φ(w, p, q), w = [X/σ_x (6), Ω/σ_Ω (3), Φ, T/σ_T],
    p = [mass, R_lift, R_cruise, 1/n], q = polar Taylor data: y = [T·ẋ/(2n)/σ_x (6),
    T·P_total/n/σ_E, BEM residuals, P_lift,f/P_max, P_lift,r/P_max, P_cruise/P_max, horizontal
    speed, dR/dΦ per station]: everything nonlinear the collocation needs at one point, the
    rest being linear in z and y (see separable.py)."""
    n_phi = node.size1_in(2)
    w = ca.SX.sym("w", 6 + 3 + n_phi + 1)
    p = ca.SX.sym("p", 4)
    q = ca.SX.sym("q", node.size1_in(4))
    x = w[0:6] * ca.DM(STATE_SCALE)
    omega = w[6:9] * SPEED_SCALE_RAD_S
    phi = w[9:9 + n_phi]
    duration = w[-1] * TIME_SCALE_S
    inv_intervals = p[3]
    xdot, power, residual, *_, total_power = node(x, omega, phi, p[:3], q)
    # dR/dΦ per station (R is station-wise, so one directional derivative along the Φ block is
    # the diagonal): the slope constraint keeps each root transversal
    slope = ca.jtimes(residual, w, ca.vertcat(ca.DM.zeros(9), ca.DM.ones(n_phi), 0))
    y = point_outputs(aircraft, x, duration, inv_intervals, xdot, total_power, power, residual, slope)
    return ca.Function("point", [w, p, q], [y], ["w", "p", "q"], ["y"])


MAP_DATA_ROWS = 10   # per rotor: ψ0, then value, slope, curvature of c_T, c_Q and c_Q⁺


def build_map_node_function(aircraft: Aircraft, maps=None) -> ca.Function:
    """(state, Ω[3], p=[mass, R_lift, R_cruise], q = map data) → (ẋ, P per rotor[3], α, L,
    T per rotor[3], Q per rotor[3], total power, P⁺ per rotor[3]): the model at one point with
    every rotor evaluated from its map (model/rotor_map.py), T = ρs²πR² c_T(ψ), Q = ρs²πR³ c_Q(ψ),
    and P⁺ = Ω ρs²πR³ c_Q⁺(ψ) ≥ P, the power the limits are imposed on. The coefficients enter
    as their second-order Taylor models about ψ0 (q, rows MAP_DATA_ROWS per rotor): exact
    value, slope and curvature at ψ = ψ0, the current iterate. With ``maps`` (front, rear,
    cruise RotorMaps, at the radii p will hold) the splines themselves are called instead
    (``RotorMap.casadi_function``) and there is no q: the paper's march, one symbolic graph."""
    x = ca.SX.sym("state", 6)
    omega = ca.SX.sym("omega", 3)
    p = ca.SX.sym("p", 3)
    q = ca.SX.sym("q", MAP_DATA_ROWS * 3) if maps is None else None
    rho = density_kg_m3(x[5], CASADI)
    axial = rotor_axial_speeds_m_s(x[0], x[1])
    radius = (p[1], p[1], p[2])
    thrusts, torques, powers, upper_powers = [], [], [], []
    for i in range(3):
        psi = advance_angle_rad(omega[i], axial[i], radius[i], CASADI)
        if maps is None:
            psi0, *data = (q[MAP_DATA_ROWS * i + j] for j in range(MAP_DATA_ROWS))
            d = psi - psi0
            c_thrust, c_torque, c_torque_upper = (v + d * (v1 + 0.5 * d * v2) for v, v1, v2 in
                                                  (data[0:3], data[3:6], data[6:9]))
        else:
            c_thrust, c_torque, c_torque_upper = maps[i].casadi_function()(psi)
        s2 = reference_speed_squared_m2_s2(omega[i], axial[i], radius[i], CASADI)
        torque = torque_from_coefficient_nm(c_torque, rho, s2, radius[i])
        thrusts.append(thrust_from_coefficient_n(c_thrust, rho, s2, radius[i]))
        torques.append(torque)
        powers.append(torque * omega[i])     # P = QΩ
        upper_powers.append(torque_from_coefficient_nm(c_torque_upper, rho, s2, radius[i]) * omega[i])
    forces = RotorForces(*thrusts, *powers)
    xdot, extras = state_derivative(aircraft, [x[i] for i in range(6)], forces, mass_kg=p[0], ops=CASADI)
    return ca.Function("map_node", [x, omega, p] + ([q] if q is not None else []),
                       [ca.vertcat(*xdot), ca.vertcat(*powers), extras["alpha_rad"], extras["lift_n"],
                        ca.vertcat(*thrusts), ca.vertcat(*torques), total_power_w(aircraft, forces),
                        ca.vertcat(*upper_powers)],
                       ["state", "omega", "p"] + (["q"] if q is not None else []),
                       ["xdot", "power", "alpha", "lift", "thrust", "torque", "total_power", "upper_power"])


def build_map_point_function(aircraft: Aircraft, node: ca.Function) -> ca.Function:
    """``build_point_function`` for the rotor-map model: w = [X/σ_x (6), Ω/σ_Ω (3), T/σ_T],
    y = [T·ẋ/(2n)/σ_x (6), T·P_total/n/σ_E, P_lift,f/P_max, P_lift,r/P_max, P_cruise/P_max,
    horizontal speed] (the same rows, without BEM residuals and slopes; the powers are the
    upper P⁺ the limits hold on)."""
    w = ca.SX.sym("w", 6 + 3 + 1)
    p = ca.SX.sym("p", 4)
    q = ca.SX.sym("q", node.size1_in(3))
    x = w[0:6] * ca.DM(STATE_SCALE)
    omega = w[6:9] * SPEED_SCALE_RAD_S
    duration = w[-1] * TIME_SCALE_S
    xdot, _, _, _, _, _, total_power, power = node(x, omega, p[:3], q)
    y = point_outputs(aircraft, x, duration, p[3], xdot, total_power, power)
    return ca.Function("map_point", [w, p, q], [y], ["w", "p", "q"], ["y"])


def rotor_map_data_numeric(maps, radii, states: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Map point data (MAP_DATA_ROWS·3 × M) at the points' advance angles: ``maps`` the three
    rotors' RotorMaps, ``radii`` their tip radii, ``states`` (M × 6), ``omega`` (3 × M)."""
    axial = rotor_axial_speeds_m_s(states[:, 0], states[:, 1])
    rows = []
    for i in range(3):
        psi = advance_angle_rad(omega[i], axial[i], radii[i])
        rows.append(psi)
        rows.extend(maps[i].taylor_numeric(psi))
    return np.vstack(rows)


# ----------------------------------------------------------------------------------------------
# Progress reporting and cancellation through IPOPT's intermediate callback
# ----------------------------------------------------------------------------------------------
@dataclass
class Progress:
    iteration: int
    objective: float          # energy, J
    constraint_violation: float
    elapsed_s: float


class _IterationCallback(ca.Callback):
    def __init__(self, nx, ng, np_):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_ = nx, ng, np_
        self.handler = None
        self.construct("iteration_callback", {"enable_fd": False})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        if name == "lam_p":
            return ca.Sparsity.dense(self.np_)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        stop = False
        if self.handler is not None:
            stop = bool(self.handler(float(arg[1]), np.asarray(arg[2]).ravel()))
        return [1 if stop else 0]


@dataclass
class Solution:
    """Raw result of one solve: the plan's numbers before they are packaged (see plan.py)."""

    request: PlanRequest
    status: str
    success: bool
    iterations: int
    build_time_s: float
    solve_time_s: float
    energy_j: float
    duration_s: float
    control_points_rad_s: np.ndarray  # (3, N)
    time_s: np.ndarray
    states: np.ndarray                # (K, 6)
    rotor_speed_rad_s: np.ndarray     # (K, 3)
    power_w: np.ndarray               # (K, 3) per rotor
    alpha_rad: np.ndarray
    lift_n: np.ndarray
    max_bem_residual: float
    z: np.ndarray                     # the NLP variables, for warm starts
    attempts: list = None             # IPOPT status of each attempt (adaptive, then monotone)
    off_branch_stations: int = 0      # (point, station) pairs whose Φ is not the canonical BEM root
    multipliers: tuple = None         # (λ_z, λ_g) at the solution, for primal-dual warm starts
    rotor_model: str = "map"          # how the NLP evaluated the rotors (ROTOR_MODELS)


class TransitionProblem:
    """One NLP structure (aircraft, N, transcription, intervals), reusable across requests."""

    def __init__(self, aircraft: Aircraft, num_control_points=8, transcription="collocation", intervals=None,
                 rotor_model="map"):
        if transcription not in TRANSCRIPTIONS:
            raise RequestError("transcription", transcription, f"one of {list(TRANSCRIPTIONS)}")
        if rotor_model not in ROTOR_MODELS:
            raise RequestError("rotor_model", rotor_model, f"one of {list(ROTOR_MODELS)}")
        t0 = time.perf_counter()
        self.aircraft = aircraft
        self.num_control_points = int(num_control_points)
        self.transcription = transcription
        self.intervals = int(intervals or DEFAULT_INTERVALS[transcription])
        # the paper's march with the map calls the maps' splines in its symbolic graph, built
        # for this aircraft's rotor radii (ProblemCache builds one per radius pair)
        self.rotor_model = rotor_model
        self.node = build_node_function(aircraft)
        self.n_phi = self.node.size1_in(2) if self.rotor_model == "lifted" else 0
        self._map_cache = {}
        self._lock = threading.Lock()
        self._build()
        self.build_time_s = time.perf_counter() - t0

    # -- layout of the decision vector z = [c (3N), T, X (6K, collocation only), Ω (3M), Φ (nΦ·M)]
    def _build(self):
        n, N = self.intervals, self.num_control_points
        collocation = self.transcription in COLLOCATION_SCHEMES
        node_fracs = np.linspace(0.0, 1.0, n + 1)
        # model evaluation points: the nodes (trapezoidal) or nodes and interval midpoints
        # (Hermite–Simpson; the paper's march evaluates its two midpoint stages there too)
        if self.transcription == "trapezoidal":
            eval_fracs = node_fracs
        else:
            eval_fracs = np.linspace(0.0, 1.0, 2 * n + 1)
        self.node_fractions, self.eval_fractions = node_fracs, eval_fracs
        # where the transcription has states: every evaluation point (collocation) or the nodes
        self.state_fractions = eval_fracs if collocation else node_fracs
        M = len(eval_fracs)
        n_states = 6 * M if collocation else 0
        # Ω at every evaluation point is its own variable tied to the splines by linear
        # constraints Ω = S c: the nonlinear model then depends only on per-point variables and
        # T, so the Hessian of the Lagrangian is block-diagonal plus one row for T.
        self.nz = 3 * N + 1 + n_states + 3 * M + self.n_phi * M
        self.M = M
        offset = 3 * N + 1
        self.layout = {"N": N, "offset_states": offset, "n_states": n_states,
                       "offset_omega": offset + n_states, "offset_phi": offset + n_states + 3 * M,
                       "node_cols": list(range(M)) if collocation else list(range(0, M, 2))}
        self._callback = None
        nlp, extra_options, self.g_slices = (self._collocation_nlp() if collocation else self._paper_nlp())
        self.ng = nlp["g"].shape[0]
        self._callback = _IterationCallback(self.nz, self.ng, 4)
        ipopt = {"print_level": 0, "tol": 1e-8, "constr_viol_tol": 1e-8, "max_iter": 1500,
                 "mu_strategy": "adaptive", "sb": "yes"}
        if self.rotor_model == "map":
            # LOQO's barrier rule instead of the quality-function search: for the map model
            # 41 instead of 74 iterations on the nominal plan, 2.6x less time over eleven
            # requests across the studies' ranges, and no spurious infeasibility at 60 m/s
            # (benchmarks/results/plan_options.txt); not measured for the lifted model
            ipopt["mu_oracle"] = "loqo"
            # MUMPS with the QAMD ordering: 5.7 instead of 7.8 ms per iteration on this KKT
            # system of ~2.5k rows (METIS, the default, pays off only on larger ones)
            ipopt["mumps_pivot_order"] = 6
        opts = {"ipopt": ipopt,
                "print_time": False, "iteration_callback": self._callback,
                "iteration_callback_ignore_errors": False, **extra_options}
        self.solver = ca.nlpsol("transition", "ipopt", nlp, opts)
        # IPOPT's adaptive barrier update is usually fastest here but can wander off to a
        # spurious infeasibility on this nonconvex problem; the monotone (Fiacco–McCormick)
        # update is the fallback, built only when first needed.
        self._nlp, self._fallback_options, self._variants = nlp, opts, {}
        self.outputs = self._outputs_function()

    def _solver_variant(self, name, **ipopt_changes):
        """The NLP's solver with some IPOPT options changed, built on first use."""
        if name not in self._variants:
            opts = dict(self._fallback_options, ipopt=dict(self._fallback_options["ipopt"], **ipopt_changes))
            self._variants[name] = ca.nlpsol(name, "ipopt", self._nlp, opts)
        return self._variants[name]

    def _warm_solver(self):
        """IPOPT started from a previous primal-dual point: variables and multipliers are
        kept where they are instead of being pushed into the interior, and the barrier starts
        small (the previous solution is already near the central path's end)."""
        return self._solver_variant(
            "transition_warm", warm_start_init_point="yes", warm_start_bound_push=1e-9, warm_start_bound_frac=1e-9,
            warm_start_slack_bound_push=1e-9, warm_start_slack_bound_frac=1e-9, warm_start_mult_bound_push=1e-9,
            mu_init=1e-5,
            # a warm start that has not converged by then is not near its optimum: the cold
            # start from the initial guess is tried next (solve)
            max_iter=WARM_MAX_ITERATIONS)

    def _primal_warm_solver(self):
        """The map NLP's re-solve: IPOPT's own start from a previous primal point (faster
        here than a primal-dual start, see ``solve``), given up after WARM_MAX_ITERATIONS."""
        return self._solver_variant("transition_primal_warm", max_iter=WARM_MAX_ITERATIONS)

    def _fallback_solver(self):
        return self._solver_variant("transition_monotone", mu_strategy="monotone")

    def _split(self, z):
        """(c [rad/s], T [s], X [physical, 6×K] or None, Ω [rad/s, 3×M], Φ [nΦ×M]) of z."""
        N, lay, M = self.num_control_points, self.layout, self.M
        c = ca.reshape(z[:3 * N], 3, N) * SPEED_SCALE_RAD_S
        duration = z[3 * N] * TIME_SCALE_S
        X = None
        if lay["n_states"]:
            X = ca.reshape(z[lay["offset_states"]:lay["offset_omega"]], 6, M) * ca.DM(STATE_SCALE)
        omega = ca.reshape(z[lay["offset_omega"]:lay["offset_phi"]], 3, M) * SPEED_SCALE_RAD_S
        phi = ca.reshape(z[lay["offset_phi"]:], self.n_phi, M)
        return c, duration, X, omega, phi

    def _collocation_nlp(self):
        """Hermite–Simpson (or trapezoidal) collocation as a separable NLP: the same constraints
        the paper states, with exact derivatives assembled from one point function
        (separable.py). Both schemes' defects are linear in the states and in the point
        outputs y = (T/2n)·ẋ/σ_x, so only the coefficient lists differ."""
        ac, n, N, M = self.aircraft, self.intervals, self.num_control_points, self.M
        lay, n_phi = self.layout, self.n_phi
        if self.rotor_model == "map":
            self.map_node = build_map_node_function(ac)
            point = build_map_point_function(ac, self.map_node)
        else:
            point = build_point_function(ac, build_node_function(ac, polar_data=True))
        ny = point.size1_out(0)
        Y_F, Y_E, Y_R, Y_P, Y_V, Y_S = 0, 6, 7, 7 + n_phi, 7 + n_phi + 3, 7 + n_phi + 4    # rows of y
        # w_k = [X_k, Ω_k, Φ_k, T] as positions in z
        k = np.arange(M)
        index = np.concatenate([lay["offset_states"] + 6 * k[None, :] + np.arange(6)[:, None],
                                lay["offset_omega"] + 3 * k[None, :] + np.arange(3)[:, None],
                                lay["offset_phi"] + n_phi * k[None, :] + np.arange(n_phi)[:, None],
                                np.full((1, M), 3 * N)])
        S = natural_spline_matrix(N, self.eval_fractions)                 # Ω(τ_k) = S c
        rows_a, cols_a, vals_a, rows_b, cols_b, vals_b = [], [], [], [], [], []
        slices, row = {}, 0

        def block(name, size):
            nonlocal row
            slices[name] = slice(row, row + size)
            row += size
            return slices[name].start

        def y_col(k_, r):
            return k_ * ny + r

        # dynamics defects, h = T/n, y = h·ẋ/(2σ_x) at each point:
        #   trapezoidal     X_{k+1} − X_k − h/2 (ẋ_k + ẋ_{k+1}) = 0
        #   Hermite–Simpson X_{k+1} − X_k − h/6 (ẋ_k + 4ẋ_m + ẋ_{k+1}) = 0            (Simpson)
        #                   X_m − (X_k + X_{k+1})/2 − h/8 (ẋ_k − ẋ_{k+1}) = 0          (Hermite)
        stride, defects = collocation_defects(self.transcription)
        r0 = block("dynamics", 6 * n * len(defects))
        for kk in range(n):
            for d, (state_terms, y_terms) in enumerate(defects):
                for i in range(6):
                    r = r0 + 6 * (len(defects) * kk + d) + i
                    for offset, coef in state_terms:
                        rows_a.append(r), cols_a.append(lay["offset_states"] + 6 * (stride * kk + offset) + i)
                        vals_a.append(coef)
                    for offset, coef in y_terms:
                        rows_b.append(r), cols_b.append(y_col(stride * kk + offset, Y_F + i)), vals_b.append(coef)
        # spline: Ω_k − S c = 0 (scaled alike)
        r0 = block("spline", 3 * M)
        for kk in range(M):
            for i in range(3):
                r = r0 + 3 * kk + i
                rows_a.append(r), cols_a.append(lay["offset_omega"] + 3 * kk + i), vals_a.append(1.0)
                for j in range(N):
                    rows_a.append(r), cols_a.append(3 * j + i), vals_a.append(-S[kk, j])
        # BEM residual R(Φ) = 0 at every station and node (eq 14)
        r0 = block("bem_residual", n_phi * M)
        for kk in range(M):
            for i in range(n_phi):
                rows_b.append(r0 + n_phi * kk + i), cols_b.append(y_col(kk, Y_R + i)), vals_b.append(1.0)
        r0 = block("lift_power", 2 * M)
        for kk in range(M):
            for i in range(2):
                rows_b.append(r0 + 2 * kk + i), cols_b.append(y_col(kk, Y_P + i)), vals_b.append(1.0)
        r0 = block("cruise_power", M)
        for kk in range(M):
            rows_b.append(r0 + kk), cols_b.append(y_col(kk, Y_P + 2)), vals_b.append(1.0)
        for name in ("pitch", "altitude_band", "final_altitude"):
            block(name, 0)       # bounds on X in this transcription
        # R decreasing through its root, dR/dΦ ≤ −s_min: the root the model's bracketed search
        # finds (R > 0 at Φ → 0, first crossing downwards). Without it the optimizer may sit on
        # the unstable middle root of a stalled station or at a fold (a double root that any
        # perturbation removes), and the plan does not re-simulate.
        # (only for polars that stall: with the linear analytic polar R has a single root)
        stalls = [not isinstance(rotor.airfoil, AnalyticPolar) for rotor, rows in rotor_groups(ac)
                  for _ in range(rows.stop - rows.start)]
        stations = [i for i in range(n_phi) if stalls[i]]
        r0 = block("bem_slope", len(stations) * M)
        for kk in range(M):
            for j, i in enumerate(stations):
                rows_b.append(r0 + len(stations) * kk + j), cols_b.append(y_col(kk, Y_S + i)), vals_b.append(1.0)
        r0 = block("final_speed", 1)
        rows_b.append(r0), cols_b.append(y_col(M - 1, Y_V)), vals_b.append(1.0)
        block("final_pitch_rate", 0)
        ng = row
        A = sp.csc_matrix((vals_a, (rows_a, cols_a)), shape=(ng, self.nz))
        B = sp.csc_matrix((vals_b, (rows_b, cols_b)), shape=(ng, ny * M))
        # objective E = Σ_k (T/n) w_k P_k (eq 24), with the scheme's own quadrature weights
        weights = np.zeros(ny * M)
        weights[Y_E::ny] = quadrature_weights(self.transcription, n)
        self.separable = SeparableNLP(point, index, self.nz, 4, A, B, weights,
                                      point_parameters=lambda p: ca.vertcat(p[:3], 1.0 / n),
                                      point_data=self._point_data(),
                                      numeric_point_parameters=lambda p: np.append(p[:3], 1.0 / n),
                                      numeric_point_data=self._numeric_point_data())
        return self.separable.nlp, self.separable.options(), slices

    def rotor_maps(self, parameters):
        """The three rotors' maps (front, rear, cruise) at the radii in the NLP parameters."""
        key = (float(parameters[1]), float(parameters[2]))
        if key not in self._map_cache:
            lift = rotor_map(self.aircraft.lift_rotor, key[0])
            self._map_cache[key] = (lift, lift, rotor_map(self.aircraft.cruise_rotor, key[1]))
        return self._map_cache[key]

    def _map_point_data(self, z, p):
        """Map Taylor data (MAP_DATA_ROWS·3 × M) at the iterate z (numeric; memoized: the
        point values and the derivative functions ask for it at the same iterate)."""
        z, p = np.asarray(z, dtype=float), np.asarray(p, dtype=float)
        key = z.tobytes() + p.tobytes()
        memo = getattr(self, "_map_data_memo", None)
        if memo is None or memo[0] != key:
            lay, M = self.layout, self.M
            states = z[lay["offset_states"]:lay["offset_omega"]].reshape(M, 6) * STATE_SCALE
            omega = z[lay["offset_omega"]:lay["offset_phi"]].reshape(M, 3).T * SPEED_SCALE_RAD_S
            memo = (key, rotor_map_data_numeric(self.rotor_maps(p), (p[1], p[1], p[2]), states, omega))
            self._map_data_memo = memo
        return memo[1]

    def _point_data(self):
        """(z, p) → polar Taylor data: numeric callback for table polars (several times faster
        than CasADi's bspline on MX), the symbolic form otherwise; rotor-map data (always
        numeric) for the map model."""
        ac = self.aircraft
        if self.rotor_model == "map":
            z, p = ca.MX.sym("z", self.nz), ca.MX.sym("p", 4)
            constant = ca.Function("map_data_constant", [z, p], [ca.MX.zeros(MAP_DATA_ROWS * 3, self.M)])
            self._map_callback = MemoizedNumeric("rotor_map_data", self._map_point_data, constant)
            return lambda z, p: self._map_callback(z, p)
        if all(hasattr(r.airfoil, "taylor_numeric") for r, _ in rotor_groups(ac)):
            # scipy's splines on all stations and points at once; held constant when
            # differentiating (zero derivatives: see separable.py)
            numeric = self._numeric_point_data()
            z = ca.MX.sym("z", self.nz)
            constant = ca.Function("polar_data_constant", [z], [ca.MX.zeros(POLAR_DATA_ROWS * self.n_phi, self.M)])
            self._polar_callback = MemoizedNumeric("polar_taylor_data", lambda z_num: numeric(z_num, None), constant)
            return lambda z, p: self._polar_callback(z)
        return lambda z, p: polar_taylor(ac, self._split(z)[4])

    def _numeric_point_data(self):
        ac, lay = self.aircraft, self.layout
        if self.rotor_model == "map":
            return self._map_point_data
        if not all(hasattr(r.airfoil, "taylor_numeric") for r, _ in rotor_groups(ac)):
            return None
        return lambda z, p: polar_taylor_numeric(ac, z[lay["offset_phi"]:].reshape(self.M, self.n_phi).T)

    def _march_node(self):
        """(x, Ω, Φ, p) → (ẋ, P, R, α, L, T, Q, total P, P for the limits) of one march point:
        the lifted node (limits on P itself), or the map node calling the maps' splines (no Φ,
        no residual; limits on P⁺)."""
        if self.rotor_model == "lifted":
            def lifted(x, om, phi, p):
                out = self.node(x, om, phi, p)
                return (*out, out[1])
            return lifted
        ac = self.aircraft
        node = build_map_node_function(
            ac, maps=self.rotor_maps((ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m)))

        def evaluate(x, om, phi, p):
            xdot, power, alpha, lift_n, thrust, torque, total, upper = node(x, om, p)
            return xdot, power, ca.SX(0, 1), alpha, lift_n, thrust, torque, total, upper
        return evaluate

    def _paper_nlp(self):
        """The paper's explicit-midpoint march (states follow from the controls, as in Ozone),
        as one SX graph differentiated by CasADi."""
        ac, lim, n, N, M = self.aircraft, self.aircraft.limits, self.intervals, self.num_control_points, self.M
        node = self._march_node()
        z = ca.SX.sym("z", self.nz)
        p = ca.SX.sym("p", 4)    # mass, lift radius, cruise radius, initial altitude
        c, duration, _, omega, phi = self._split(z)
        S = ca.DM(natural_spline_matrix(N, self.eval_fractions))
        spline_defect = (omega - ca.mtimes(c, S.T)) / SPEED_SCALE_RAD_S
        dt = duration / n
        model_p = p[:3]
        X_k = ca.vertcat(ac.mission.initial_speed_m_s, 0, 0, 0, 0, p[3])
        power_cols, limit_cols, res_cols, states, alpha_cols, lift_cols = [], [], [], [X_k], [], []
        eval_states = []
        energy = 0
        for k in range(n):
            f1, p1, r1, a1, l1, _, _, _, u1 = node(X_k, omega[:, 2 * k], phi[:, 2 * k], model_p)
            alpha_cols.append(a1)
            lift_cols.append(l1)
            x_mid = X_k + dt / 2 * f1
            eval_states += [X_k, x_mid]
            f2, p2, r2, _, _, _, _, total2, u2 = node(x_mid, omega[:, 2 * k + 1], phi[:, 2 * k + 1], model_p)
            X_k = X_k + dt * f2
            energy = energy + dt * total2
            power_cols += [p1, p2]
            limit_cols += [u1, u2]
            res_cols += [r1, r2]
            states.append(X_k)
        _, pN, rN, aN, lN, _, _, _, uN = node(X_k, omega[:, 2 * n], phi[:, 2 * n], model_p)
        power = ca.horzcat(*power_cols, pN)
        limited = ca.horzcat(*limit_cols, uN)
        residual = ca.horzcat(*res_cols, rN)
        node_states = ca.horzcat(*states)
        final = node_states[:, -1]
        blocks = [("dynamics", []),
                  ("spline", [ca.vec(spline_defect)]),
                  ("bem_residual", [ca.vec(residual)]),
                  ("lift_power", [ca.vec(limited[0:2, :]) / lim.lift_power_max_w]),
                  ("cruise_power", [limited[2, :].T / lim.cruise_power_max_w]),
                  ("pitch", [node_states[2, 1:].T]),
                  ("altitude_band", [node_states[5, 1:].T - p[3]]),
                  ("final_altitude", [final[5] - p[3]]),
                  ("final_speed", [horizontal_speed_m_s(final[0], final[1], final[2], CASADI)]),
                  ("final_pitch_rate", [final[3]])]
        g_parts, slices, start = [], {}, 0
        for name, parts in blocks:
            expr = ca.vertcat(*parts) if parts else ca.SX(0, 1)
            slices[name] = slice(start, start + expr.shape[0])
            start += expr.shape[0]
            g_parts.append(expr)
        self._paper_eval_states = ca.Function("eval_states", [z, p], [ca.horzcat(*eval_states, X_k)])
        self._paper_outputs = ca.Function(
            "outputs", [z, p], [energy, duration, c, node_states, omega, power, ca.horzcat(*alpha_cols, aN),
                                ca.horzcat(*lift_cols, lN),
                                ca.mmax(ca.fabs(residual)) if residual.numel() else ca.SX(0.0)])
        return {"x": z, "p": p, "f": energy / ENERGY_SCALE_J, "g": ca.vertcat(*g_parts)}, {}, slices

    def _outputs_function(self):
        """z, p → energy, T, c, node states, Ω, P, α, L, max |BEM residual| (MX, mapped node)."""
        if self.transcription == "paper":
            return self._paper_outputs
        if self.rotor_model == "map":
            return self._map_outputs
        z, p = ca.MX.sym("z", self.nz), ca.MX.sym("p", 4)
        c, duration, X, omega, phi = self._split(z)
        M = self.M
        _, power, residual, alpha, lift, _, _, total = self.node.map(M)(X, omega, phi, ca.repmat(p[:3], 1, M))
        energy = duration / self.intervals * ca.mtimes(total, ca.DM(quadrature_weights(self.transcription, self.intervals)))
        return ca.Function("outputs", [z, p], [energy, duration, c, X, omega, power, alpha, lift,
                                               ca.mmax(ca.fabs(residual))])

    def _map_outputs(self, z, p):
        """``_outputs_function``'s values for the map model (numeric; BEM residual 0: there
        is no inflow variable)."""
        z, p = np.asarray(z, dtype=float).ravel(), np.asarray(p, dtype=float).ravel()
        c, duration, X, omega, _ = (np.asarray(v) for v in self._split(ca.DM(z)))
        M = self.M
        q = self._map_point_data(z, p)
        _, power, alpha, lift, _, _, total, _ = (np.asarray(v) for v in self.map_node.map(M)(
            X, omega, np.tile(p[:3, None], (1, M)), q))
        energy = duration / self.intervals * total @ quadrature_weights(self.transcription, self.intervals)
        return energy, duration, c, X, omega, power, alpha, lift, np.array(0.0)

    # -- bounds ---------------------------------------------------------------------------------
    def _bounds(self, req: PlanRequest):
        ac, lim = self.aircraft, self.aircraft.limits
        N, n = self.num_control_points, self.intervals
        lbz, ubz = np.full(self.nz, -np.inf), np.full(self.nz, np.inf)
        lbz[:3 * N], ubz[:3 * N] = -1.0, lim.rotor_speed_max_rad_s / SPEED_SCALE_RAD_S
        lbz[3 * N], ubz[3 * N] = DURATION_BOUNDS_S[0] / TIME_SCALE_S, DURATION_BOUNDS_S[1] / TIME_SCALE_S
        off, ns = self.layout["offset_states"], self.layout["n_states"]
        if ns:
            K = ns // 6
            lo = np.tile([-np.inf, -np.inf, -lim.pitch_max_rad, -np.inf, -np.inf, -np.inf], K)
            hi = -lo
            x0 = ac.initial_state(req.altitude_m)
            band = ac.mission.altitude_band_m
            lo[5::6], hi[5::6] = req.altitude_m - band, req.altitude_m + band   # |h − h0| ≤ band
            lo[:6], hi[:6] = x0, x0                    # initial state fixed
            lo[6 * (K - 1) + 5], hi[6 * (K - 1) + 5] = req.altitude_m, req.altitude_m   # h_f = h_0
            lo[6 * (K - 1) + 3], hi[6 * (K - 1) + 3] = 0.0, 0.0    # q_f = 0
            lbz[off:off + ns], ubz[off:off + ns] = lo / np.tile(STATE_SCALE, K), hi / np.tile(STATE_SCALE, K)
        lbz[off + ns:off + ns + 3 * self.M] = 0.0                               # Ω ≥ 0
        ubz[off + ns:off + ns + 3 * self.M] = lim.rotor_speed_max_rad_s / SPEED_SCALE_RAD_S
        # final lift power P = QΩ = 0, imposed as Ω_lift,f = 0: the same set of optima without
        # the degenerate constraint gradient ∂(QΩ)/∂Ω = Q(Ω=0) ≈ 0 that makes multipliers blow up
        last = off + ns + 3 * (self.M - 1)
        ubz[last:last + 2] = 0.0
        lbz[off + ns + 3 * self.M:], ubz[off + ns + 3 * self.M:] = PHI_EPS, 0.5 * np.pi - PHI_EPS
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        s = self.g_slices
        lp = s["lift_power"]
        ubg[lp] = 1.0
        ubg[s["cruise_power"]] = 1.0
        lbg[s["pitch"]], ubg[s["pitch"]] = -lim.pitch_max_rad, lim.pitch_max_rad
        lbg[s["final_speed"]], ubg[s["final_speed"]] = req.final_speed_m_s, np.inf
        if "bem_slope" in s:
            lbg[s["bem_slope"]], ubg[s["bem_slope"]] = -np.inf, -BEM_SLOPE_MIN
        band = ac.mission.altitude_band_m
        lbg[s["altitude_band"]], ubg[s["altitude_band"]] = -band, band
        return lbz, ubz, lbg, ubg

    def parameters(self, req: PlanRequest):
        return np.array([req.mass_kg, req.lift_rotor_diameter_m / 2, req.cruise_rotor_diameter_m / 2, req.altitude_m])

    # -- initial guess: trimmed hover blending into a cruise ramp -------------------------------
    def initial_guess(self, req: PlanRequest) -> np.ndarray:
        ac = self.aircraft.with_changes(req.mass_kg, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
        N, n = self.num_control_points, self.intervals
        duration = 15.0 * req.final_speed_m_s / 45.0 + 2.0
        omega_hover, _, _ = hover_trim(ac, req.altitude_m)
        rho = float(density_kg_m3(req.altitude_m))
        # cruise-rotor speed that uses ~90 % of the cruise power at half the final speed
        candidates = np.linspace(1.0, ac.limits.rotor_speed_max_rad_s, 400)
        power = rotor_loads(ac.cruise_rotor, candidates, 0.5 * req.final_speed_m_s, rho).power_w
        below = np.flatnonzero(power < 0.9 * ac.limits.cruise_power_max_w)
        omega_cruise = float(candidates[below[-1]]) if below.size else float(candidates[0])

        def speeds(tau):
            lift = omega_hover * np.clip(1.0 - tau / 0.8, 0.0, 1.0) ** 0.5
            return np.stack([lift, lift, np.full_like(tau, omega_cruise)], -1)

        tau_knots = knot_fractions(N)
        c = speeds(tau_knots).T                                   # (3, N)
        tau = self.eval_fractions
        speed = ac.mission.initial_speed_m_s + (req.final_speed_m_s * 1.02 - ac.mission.initial_speed_m_s) * tau
        eval_states = np.zeros((len(tau), 6))
        eval_states[:, 0] = speed
        eval_states[:, 2] = 0.5 * ac.limits.pitch_max_rad * np.sin(np.pi * tau)
        eval_states[:, 4] = np.concatenate([[0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(tau) * duration)])
        eval_states[:, 5] = req.altitude_m
        omega_eval = np.maximum(natural_spline_matrix(N, self.eval_fractions) @ c.T, 0.0)
        z = [np.ravel(c, order="F") / SPEED_SCALE_RAD_S, [duration / TIME_SCALE_S]]
        if self.layout["n_states"]:
            z.append(np.ravel(eval_states / STATE_SCALE, order="C"))
        z.append(np.ravel(omega_eval.T, order="F") / SPEED_SCALE_RAD_S)
        if self.n_phi:
            z.append(np.ravel(self._inflow_angles(ac, eval_states, omega_eval, rho), order="F"))
        return np.concatenate(z)

    def _inflow_angles(self, ac, states, omega, rho):
        u, w = states[:, 0], states[:, 1]
        lift = ac.lift_rotor
        phi_f = solve_inflow_angle(omega[:, 0], -w, lift, station_geometry(lift))
        phi_r = solve_inflow_angle(omega[:, 1], -w, lift, station_geometry(lift))
        phi_c = solve_inflow_angle(omega[:, 2], u, ac.cruise_rotor, station_geometry(ac.cruise_rotor))
        phi = np.concatenate([phi_f, phi_r, phi_c], axis=1).T     # (nΦ, M)
        return np.clip(phi, 2 * PHI_EPS, 0.5 * np.pi - 2 * PHI_EPS)

    # -- solve ----------------------------------------------------------------------------------
    def solve(self, request: PlanRequest, initial_z=None, on_progress=None, should_stop=None,
              fixed_control_points=None, initial_multipliers=None) -> Solution:
        """Solves for ``request`` (already resolved). ``on_progress(Progress)`` is called at every
        IPOPT iteration; a true ``should_stop()`` ends the solve (status User_Requested_Stop).
        ``fixed_control_points`` {(group index 0–2, knot j): rad/s} pins control points (the
        optimality check of the tests: the optimum over a pinned set is never lower).
        ``initial_multipliers`` (λ_z, λ_g) of a previous solution, with ``initial_z``, make
        this a primal-dual warm start."""
        req = request
        if self.transcription == "paper" and self.rotor_model == "map":
            own = {"lift_rotor_diameter_m": 2 * self.aircraft.lift_rotor.radius_m,
                   "cruise_rotor_diameter_m": 2 * self.aircraft.cruise_rotor.radius_m}
            for field, diameter in own.items():
                if abs(getattr(req, field) - diameter) > 1e-9:
                    raise RequestError(field, getattr(req, field),
                                       f"[{diameter}, {diameter}]: this march holds the rotor maps of that diameter "
                                       "(ProblemCache builds a march per diameter)")
        with self._lock:   # one IPOPT instance per problem: serialize callers
            t0 = time.perf_counter()
            lbz, ubz, lbg, ubg = self._bounds(req)
            for (group, knot), value in (fixed_control_points or {}).items():
                lbz[3 * knot + group] = ubz[3 * knot + group] = value / SPEED_SCALE_RAD_S
            z0 = self.initial_guess(req) if initial_z is None else np.clip(initial_z, lbz, ubz)
            iteration = [0]

            def handler(f, g):
                viol = float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))
                if on_progress is not None:
                    on_progress(Progress(iteration[0], f * ENERGY_SCALE_J, viol, time.perf_counter() - t0))
                iteration[0] += 1
                return bool(should_stop and should_stop())

            self._callback.handler = handler
            attempts = []
            try:
                solver = self.solver
                args = dict(p=self.parameters(req), lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
                if initial_z is not None and initial_multipliers is not None:
                    if self.rotor_model == "map":
                        # the map NLP re-solves fastest from the previous primal point alone,
                        # with IPOPT's own start for the multipliers and barrier: 48–67
                        # iterations for V_f 40/46/50 from the 45 m/s optimum, against 50–159
                        # primal-dual (benchmarks/results/plan_options.txt)
                        solver = self._primal_warm_solver()
                        result = solver(x0=z0, **args)
                    else:
                        solver = self._warm_solver()
                        result = solver(x0=z0, lam_x0=initial_multipliers[0], lam_g0=initial_multipliers[1], **args)
                    attempts.append("warm start: " + solver.stats().get("return_status"))
                    if not solver.stats().get("success") and not attempts[-1].endswith("User_Requested_Stop"):
                        # cold, from the initial guess (the warm point led IPOPT astray)
                        solver = self.solver
                        result = solver(x0=np.clip(self.initial_guess(req), lbz, ubz), **args)
                        attempts.append(solver.stats().get("return_status"))
                else:
                    result = solver(x0=z0, **args)
                    attempts.append(solver.stats().get("return_status"))
                if not solver.stats().get("success") and not attempts[-1].endswith("User_Requested_Stop"):
                    solver = self._fallback_solver()
                    z_retry = self.initial_guess(req)
                    result = solver(x0=z_retry, p=self.parameters(req), lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
                    attempts.append(solver.stats().get("return_status"))
                # the BEM residual can have several roots (stalled inboard stations at low
                # advance ratio) and the optimizer is free to use any of them; the model's
                # answer is the smallest (bem.solve_inflow_angle). Where the optimum sits on
                # another branch, confine Φ below the next root and re-solve from there.
                off_branch_stations = 0
                for branch_pass in range(MAX_BRANCH_PASSES + 1 if self.n_phi else 0):
                    if not solver.stats().get("success"):
                        break
                    z = np.asarray(result["x"]).ravel()
                    phi_upper, phi_canonical, off_branch = self.inflow_branch(req, z)
                    off_branch_stations = int(off_branch.sum())
                    if not off_branch.any() or branch_pass == MAX_BRANCH_PASSES:
                        break
                    phi_slice = slice(self.layout["offset_phi"], self.nz)
                    ubz[phi_slice] = np.minimum(ubz[phi_slice], np.ravel(phi_upper, order="F"))
                    z[phi_slice] = np.where(np.ravel(off_branch, order="F"), np.ravel(phi_canonical, order="F"),
                                            z[phi_slice])
                    solver = self._warm_solver()
                    result = solver(x0=np.clip(z, lbz, ubz), lam_x0=result["lam_x"], lam_g0=result["lam_g"],
                                    p=self.parameters(req), lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
                    attempts.append(f"branch fix ({int(off_branch.sum())} stations): " + solver.stats().get("return_status"))
            finally:
                self._callback.handler = None
            stats = dict(solver.stats())
            if len(attempts) > 1:
                stats["iter_count"] = iteration[0]       # both attempts
            stats["attempts"] = attempts
            stats["off_branch_stations"] = off_branch_stations
            solve_time = time.perf_counter() - t0
        z = np.asarray(result["x"]).ravel()
        solution = self._package(req, z, stats, solve_time)
        solution.multipliers = (np.asarray(result["lam_x"]).ravel(), np.asarray(result["lam_g"]).ravel())
        return solution

    def warm_start_from(self, num_control_points: int, z, multipliers=None):
        """(z, multipliers) for this problem from a solution of the same transcription and grid
        with ``num_control_points`` knots (a neighbour in a sweep). The same N: unchanged. Another
        N: the new knots are the least-squares fit of the new splines to the old rotor speeds at
        the evaluation points, everything else (T, states, Ω, Φ and the constraint multipliers,
        whose layout does not depend on N) is kept; the knots' bound multipliers start at 0."""
        N_old, N = int(num_control_points), self.num_control_points
        z = np.asarray(z, dtype=float)
        if N_old == N:
            return z, multipliers
        if z.size != self.nz - 3 * N + 3 * N_old:
            raise ValueError(f"warm start from N={N_old}: {z.size} variables, not this grid's")
        omega = z[3 * N_old + 1 + self.layout["n_states"]:][:3 * self.M].reshape(self.M, 3)   # scaled, (M, 3)
        S = natural_spline_matrix(N, self.eval_fractions)
        c = np.linalg.lstsq(S, omega, rcond=None)[0]                          # (N, 3)
        z_new = np.concatenate([c.ravel(), z[3 * N_old:]])
        if multipliers is None:
            return z_new, None
        lam_z, lam_g = multipliers
        return z_new, (np.concatenate([np.zeros(3 * N), np.asarray(lam_z)[3 * N_old:]]), lam_g)

    def eval_point_states(self, req: PlanRequest, z) -> np.ndarray:
        """Physical states (M × 6) at the model's evaluation points."""
        if self.transcription == "paper":
            return np.asarray(self._paper_eval_states(z, self.parameters(req))).T
        return np.asarray(self._split(ca.DM(z))[2]).T

    def inflow_branch(self, req: PlanRequest, z):
        """(Φ upper bounds confining each station to its canonical root, the canonical Φ,
        stations whose Φ in z is on another branch), each nΦ × M."""
        ac = self.aircraft.with_changes(req.mass_kg, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
        _, _, _, omega, phi = self._split(ca.DM(z))
        omega, phi = np.asarray(omega), np.asarray(phi)
        states = self.eval_point_states(req, z)
        axial = {0: -states[:, 1], 1: -states[:, 1], 2: states[:, 0]}
        uppers, lowers, canon = [], [], []
        for g, (rotor, _) in enumerate(rotor_groups(ac)):
            geom = station_geometry(rotor)
            first_lo, first_hi, found, next_lo = propeller_root_cells(omega[g], axial[g], rotor, geom)
            uppers.append(np.where(found, next_lo, 0.5 * np.pi - PHI_EPS).T)
            lowers.append(np.where(found, first_lo, PHI_EPS).T)
            canon.append(np.where(found, solve_inflow_angle(omega[g], axial[g], rotor, geom), np.nan).T)
        upper, lower, canonical = np.vstack(uppers), np.vstack(lowers), np.vstack(canon)
        # off branch: above the next root's cell where a canonical root exists
        off = np.isfinite(canonical) & (phi > upper + 1e-9)
        return np.maximum(upper, lower), np.where(np.isfinite(canonical), canonical, phi), off

    def _package(self, req, z, stats, solve_time) -> Solution:
        energy, duration, c, node_states, omega, power, alpha, lift, max_res = (
            np.asarray(v) for v in self.outputs(z, self.parameters(req)))
        cols = self.layout["node_cols"]
        return Solution(
            request=req, status=str(stats.get("return_status", "unknown")), success=bool(stats.get("success", False)),
            iterations=int(stats.get("iter_count", 0)), build_time_s=self.build_time_s, solve_time_s=solve_time,
            attempts=list(stats.get("attempts", [])), off_branch_stations=stats.get("off_branch_stations", 0),
            energy_j=float(energy.item()), duration_s=float(duration.item()), control_points_rad_s=c,
            time_s=self.state_fractions * float(duration.item()), states=node_states.T,
            rotor_speed_rad_s=omega[:, cols].T, power_w=power[:, cols].T, alpha_rad=alpha.ravel()[:len(cols)],
            lift_n=lift.ravel(), max_bem_residual=float(max_res.item()), z=z, rotor_model=self.rotor_model)


def collocation_defects(transcription: str):
    """(points per interval, defects) of a collocation scheme. Each defect is a pair of
    (point offset within the interval, coefficient) lists, one on the states X and one on
    y = h·ẋ/2 (h = T/n), whose sums vanish on the exact solution:
      trapezoidal      X_1 − X_0 − (y_0 + y_1)
      Hermite–Simpson  X_2 − X_0 − (y_0 + 4 y_1 + y_2)/3        Simpson, h/6 (ẋ_0 + 4ẋ_m + ẋ_1)
                       X_1 − (X_0 + X_2)/2 − (y_0 − y_2)/4      Hermite, h/8 (ẋ_0 − ẋ_1)
    (offsets 0, 1, 2 = start, midpoint, end for Hermite–Simpson)."""
    if transcription == "trapezoidal":
        return 1, [([(1, 1.0), (0, -1.0)], [(0, -1.0), (1, -1.0)])]
    return 2, [([(2, 1.0), (0, -1.0)], [(0, -1 / 3), (1, -4 / 3), (2, -1 / 3)]),
               ([(1, 1.0), (0, -0.5), (2, -0.5)], [(0, -0.25), (2, 0.25)])]


def quadrature_weights(transcription: str, intervals: int) -> np.ndarray:
    """Weights w_k of ∫ f dt ≈ (T/n) Σ w_k f(τ_k) over the scheme's evaluation points:
    trapezoid (1/2, 1, …, 1, 1/2) or Simpson (1/6, 4/6, 2/6, …, 4/6, 1/6)."""
    if transcription == "trapezoidal":
        w = np.ones(intervals + 1)
        w[[0, -1]] = 0.5
        return w
    w = np.tile([2 / 6, 4 / 6], intervals)
    w = np.append(w, 1 / 6)
    w[0] = 1 / 6
    return w


class ProblemCache:
    """Built problems by structure, so repeated requests only solve (thread-safe)."""

    def __init__(self, aircraft: Aircraft, rotor_model="map"):
        if rotor_model not in ROTOR_MODELS:
            raise RequestError("rotor_model", rotor_model, f"one of {list(ROTOR_MODELS)}")
        self.aircraft = aircraft
        self.rotor_model = rotor_model
        self._problems = {}
        self._last_z = {}
        self._lock = threading.Lock()

    def get(self, req: PlanRequest) -> TransitionProblem:
        key = (req.num_control_points, req.transcription, req.intervals)
        aircraft = self.aircraft
        if self._march_with_maps(req):
            # its symbolic graph holds the maps of one radius pair: one problem per pair
            key += (req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
            aircraft = aircraft.with_changes(None, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
        with self._lock:
            if key not in self._problems:
                self._problems[key] = TransitionProblem(aircraft, *key[:3], rotor_model=self.rotor_model)
            return self._problems[key]

    def _march_with_maps(self, req):
        return req.transcription == "paper" and self.rotor_model == "map"

    def solve(self, request: PlanRequest, warm_start=True, on_progress=None, should_stop=None) -> Solution:
        req = resolve_request(request, self.aircraft, self.rotor_model)
        problem = self.get(req)
        key = (req.num_control_points, req.transcription, req.intervals)
        if self._march_with_maps(req):
            key += (req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
        previous = self._last_z.get(key) if warm_start else None
        z0, multipliers = previous if previous is not None else (None, None)
        solution = problem.solve(req, initial_z=z0, on_progress=on_progress, should_stop=should_stop,
                                 initial_multipliers=multipliers)
        if solution.success:
            self._last_z[key] = (solution.z, solution.multipliers)
        return solution


def efficiency_of(solution: Solution, aircraft: Aircraft) -> float:
    """Eq 25 recomputed from the solution's states and energy."""
    return float(transition_efficiency(solution.request.mass_kg, aircraft.gravity_m_s2,
                                       solution.states[0], solution.states[-1], solution.energy_j))
