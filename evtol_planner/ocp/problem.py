"""The minimum-energy constant-altitude transition (paper eqs 22–23, Table 3) as an NLP:

    min_{c, T}  E = ∫₀ᵀ P dt  (eq 24)  + R (regularization.py)
    s.t.        the dynamics (transcriptions.py), the rotor speeds Ω = S c of the splines,
                the constraints of constraints.py

with the decision vector of layout.py and the rotors from their maps (rotor_models.py), solved
by IPOPT (ipopt.py). One problem is one structure (aircraft, N, transcription, intervals):
mass, rotor radii and altitude are NLP parameters and the target speed a bound, so a new
request is a solve, not a rebuild.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from ..model.aircraft import Aircraft, hover_trim
from ..model.atmosphere import density_kg_m3
from ..model.bem import rotor_loads
from ..model.pitch import tail_of
from ..request import (DEFAULT_INTERVALS, TRANSCRIPTIONS, PlanRequest, RequestError, check_transcription,
                       initial_state)
from .constraints import DURATION_BOUNDS_S, variable_bounds
from .ipopt import Solvers, progress_handler
from .layout import SPEED_SCALE_RAD_S, Layout
from .regularization import DEFAULT_REGULARIZATION, ENERGY_SCALE_J, Regularization
from .rotor_models import RotorMapModel
from .splines import knot_fractions, natural_spline_matrix
from .transcriptions import TRANSCRIPTION_SCHEMES, Setup


@dataclass
class Solution:
    """One solve's numbers before they are packaged (plan.py). Arrays at the plan's points."""

    request: PlanRequest
    status: str
    success: bool
    iterations: int                   # over all attempts
    build_time_s: float
    solve_time_s: float
    energy_j: float                   # E alone, without the regularization
    regularization_j: float           # R at the optimum
    regularization: Regularization
    duration_s: float
    control_points_rad_s: np.ndarray  # (3, N)
    time_s: np.ndarray
    states: np.ndarray                # (K, 6)
    rotor_speed_rad_s: np.ndarray     # (K, 3)
    power_w: np.ndarray               # (K, 3) per rotor
    alpha_rad: np.ndarray
    lift_n: np.ndarray
    z: np.ndarray                     # the NLP variables, for warm starts
    attempts: list                    # 'start: IPOPT status' of each attempt
    rotor_model: str = "map"
    multipliers: tuple = None         # (λ_z, λ_g) at the optimum, for a primal-dual warm start
    elevator_rad: np.ndarray = None                  # (K,) with a tail, else None
    elevator_control_points_rad: np.ndarray = None   # (N,) with a tail, else None
    electrical_energy_j: float = None                # from the battery (powertrain.py); = E without one


class TransitionProblem:
    """One NLP structure, reusable across requests (thread-safe: solves are serialized)."""

    def __init__(self, aircraft: Aircraft, num_control_points=8, transcription="collocation", intervals=None,
                 regularization: Regularization = DEFAULT_REGULARIZATION):
        if transcription not in TRANSCRIPTIONS:
            raise RequestError("transcription", transcription, f"one of {list(TRANSCRIPTIONS)}")
        t0 = time.perf_counter()
        self.aircraft, self.transcription = aircraft, transcription
        self.scheme = TRANSCRIPTION_SCHEMES[transcription]
        self.num_control_points = int(num_control_points)
        self.intervals = int(intervals or DEFAULT_INTERVALS[transcription])
        self.regularization = regularization
        fractions = self.scheme.evaluation_fractions(self.intervals)
        check_transcription(transcription, aircraft)
        self.layout = Layout(self.num_control_points, len(fractions), len(fractions) if self.scheme.has_states else 0,
                             tail_of(aircraft) is not None)
        self.rotor_model = RotorMapModel(aircraft)
        self.fractions = fractions
        self.built = self.scheme.build(Setup(aircraft, self.layout, self.intervals, fractions, self.rotor_model,
                                             regularization.hessian(self.layout)))
        self.constraints = self.built.constraints
        self.solvers = Solvers(self.built.nlp, self.constraints.size, 4, self.built.options)
        self._lock = threading.Lock()
        self.build_time_s = time.perf_counter() - t0

    def parameters(self, req: PlanRequest) -> np.ndarray:
        """p = [mass, R_lift, R_cruise, h_0]."""
        return np.array([req.mass_kg, req.lift_rotor_diameter_m / 2, req.cruise_rotor_diameter_m / 2, req.altitude_m])

    def bounds(self, req: PlanRequest):
        """(lbz, ubz, lbg, ubg) for a resolved request."""
        return (*variable_bounds(self.layout, self.aircraft, req, self.fractions), *self.constraints.bounds(req))

    def initial_guess(self, req: PlanRequest) -> np.ndarray:
        """Trimmed hover blending into a cruise ramp: lift rotors from hover trim to 0 at 80 %
        of T, the cruise rotor at ~90 % of its power limit at half the final speed, u linear to
        1.02 V_f, a half-sine of pitch. From a given state (u₀ > 0) the same ramp from where
        u₀ lies on it: a fraction f = u₀/V_f of the transition done, T shortened by it."""
        ac = self.aircraft.with_changes(req.mass_kg, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
        x0 = np.asarray(initial_state(req, self.aircraft), dtype=float)
        done = min(max(x0[0] / req.final_speed_m_s, 0.0), 0.9)
        duration = max(3.0, (15.0 * req.final_speed_m_s / 45.0 + 2.0) * (1.0 - done))
        omega_hover, _, _ = hover_trim(ac, req.altitude_m)
        candidates = np.linspace(1.0, ac.limits.rotor_speed_max_rad_s, 400)
        power = rotor_loads(ac.cruise_rotor, candidates, 0.5 * req.final_speed_m_s,
                            float(density_kg_m3(req.altitude_m))).power_w
        below = np.flatnonzero(power < 0.9 * ac.limits.cruise_power_max_w)
        omega_cruise = float(candidates[below[-1]]) if below.size else float(candidates[0])

        def speeds(tau):
            lift = omega_hover * np.clip(1.0 - (done + (1 - done) * tau) / 0.8, 0.0, 1.0) ** 0.5
            return np.stack([lift, lift, np.full_like(tau, omega_cruise)])        # (3, len τ)

        controls = speeds(knot_fractions(self.num_control_points))
        tau = self.fractions
        speed = x0[0] + (req.final_speed_m_s * 1.02 - x0[0]) * tau
        states = np.zeros((6, len(tau)))
        states[0] = speed
        states[1] = x0[1] * (1 - tau)
        states[2] = x0[2] * (1 - tau) + 0.5 * ac.limits.pitch_max_rad * np.sin(np.pi * tau)
        states[3] = x0[3] * (1 - tau)
        states[4] = np.concatenate([[0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(tau) * duration)])
        states[5] = req.altitude_m + (x0[5] - req.altitude_m) * (1 - tau)
        rotor_speeds = np.maximum(natural_spline_matrix(self.num_control_points, tau) @ controls.T, 0.0).T
        elevator = None if req.initial_elevator_rad is None else np.full(len(tau), req.initial_elevator_rad)
        knots = None if elevator is None else np.full(self.num_control_points, req.initial_elevator_rad)
        return self.layout.pack(controls, duration, rotor_speeds, states if self.scheme.has_states else None,
                                knots, elevator)

    def solve(self, request: PlanRequest, initial_z=None, on_progress=None, should_stop=None,
              fixed_control_points=None, policy=None, initial_multipliers=None, max_iterations=None) -> Solution:
        """Solves for ``request`` (already resolved), from ``initial_z`` (a warm start) if
        given, else from the initial guess (ipopt.Solvers.solve has the fallbacks).
        ``on_progress(Progress)`` is called at every IPOPT iteration; a true ``should_stop()``
        ends the solve (status User_Requested_Stop). ``fixed_control_points`` {(group 0–2,
        knot j): rad/s} pins control points (the tests' optimality check). ``policy``:
        ipopt.Solvers.solve's (e.g. ipopt.REPLAN_POLICY for a closed-loop re-plan);
        ``initial_multipliers`` (λ_z, λ_g) of a solution on this grid start the duals too;
        ``max_iterations`` caps each attempt."""
        req = request
        # the graph holds the rotor maps of the problem's own radii
        for field, radius in zip(("lift_rotor_diameter_m", "cruise_rotor_diameter_m"), self.rotor_model.radii_m):
            if abs(getattr(req, field) - 2 * radius) > 1e-9:
                raise RequestError(field, getattr(req, field), f"[{2 * radius}, {2 * radius}]: this problem holds "
                                   "the rotor maps of that diameter (ProblemCache builds one per diameter pair)")
        with self._lock:
            t0 = time.perf_counter()
            lbz, ubz, lbg, ubg = self.bounds(req)
            for (group, knot), value in (fixed_control_points or {}).items():
                lbz[self.layout.index("controls", group, knot)] = value / SPEED_SCALE_RAD_S
                ubz[self.layout.index("controls", group, knot)] = value / SPEED_SCALE_RAD_S
            p = self.parameters(req)
            args = dict(p=p, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
            if initial_multipliers is not None:
                args.update(lam_x0=initial_multipliers[0], lam_g0=initial_multipliers[1])
            warm = None if initial_z is None else np.clip(initial_z, lbz, ubz)
            result, stats, attempts, iterations = self.solvers.solve(
                args, lambda: np.clip(self.initial_guess(req), lbz, ubz), warm,
                progress_handler(lbg, ubg, ENERGY_SCALE_J, on_progress, should_stop), policy, max_iterations)
            solve_time = time.perf_counter() - t0
        z = np.asarray(result["x"]).ravel()
        out = self.built.outputs(z, p)
        controls = np.asarray(out["controls"])
        elevator_knots = out.get("elevator_controls")
        return Solution(
            request=req, status=str(stats.get("return_status", "unknown")), success=bool(stats.get("success", False)),
            iterations=iterations, build_time_s=self.build_time_s, solve_time_s=solve_time,
            energy_j=out["energy_j"],
            regularization_j=self.regularization.value_j(controls, out["duration_s"], elevator_knots),
            regularization=self.regularization, duration_s=out["duration_s"],
            control_points_rad_s=controls, time_s=out["fractions"] * out["duration_s"], states=out["states"],
            rotor_speed_rad_s=out["rotor_speeds"], power_w=out["power"], alpha_rad=out["alpha"], lift_n=out["lift"],
            z=z, attempts=attempts, rotor_model=self.rotor_model.name,
            multipliers=(np.asarray(result["lam_x"]).ravel(), np.asarray(result["lam_g"]).ravel()),
            elevator_rad=out.get("elevator"), elevator_control_points_rad=elevator_knots,
            electrical_energy_j=out["electrical_energy_j"])

    def shifted(self, solution: Solution, elapsed_s: float) -> np.ndarray:
        """z for the rest of ``solution`` (any grid of a state-carrying transcription) after
        its first ``elapsed_s``: T − elapsed, states and rotor speeds interpolated onto this
        grid, the knots fitted to the speeds. The warm start of a closed-loop re-plan."""
        duration = float(solution.duration_s)
        remaining = max(duration - elapsed_s, DURATION_BOUNDS_S[0])
        t_new = elapsed_s + self.fractions * remaining          # the new points on the old time axis

        def resample(rows):
            return np.stack([np.interp(t_new, solution.time_s, r) for r in rows])
        speeds = resample(solution.rotor_speed_rad_s.T)
        states = resample(solution.states.T) if self.scheme.has_states else None
        if states is not None:
            states[4] -= states[4, 0]
        S = natural_spline_matrix(self.num_control_points, self.fractions)
        controls = np.linalg.lstsq(S, speeds.T, rcond=None)[0].T
        elevator = knots = None
        if self.layout.elevator and solution.elevator_rad is not None:
            elevator = resample(np.asarray(solution.elevator_rad)[None, :])[0]
            knots = np.linalg.lstsq(S, elevator, rcond=None)[0]
        return self.layout.pack(controls, remaining, speeds, states, knots, elevator)

    def warm_start_from(self, num_control_points: int, z) -> np.ndarray:
        """z for this problem from a solution of the same transcription and grid with
        ``num_control_points`` knots (a neighbour in a sweep). The same N: unchanged. Another
        N: the new knots are the least-squares fit of the new splines to the old rotor speeds
        at the evaluation points; T, states and Ω are kept."""
        N_old, N = int(num_control_points), self.num_control_points
        z = np.asarray(z, dtype=float)
        if N_old == N:
            return z
        old = Layout(N_old, self.layout.points, self.layout.state_points, self.layout.elevator)
        if z.size != old.size:
            raise ValueError(f"warm start from N={N_old}: {z.size} variables, not this grid's")
        v = old.split(z)
        S = natural_spline_matrix(N, self.fractions)
        controls = np.linalg.lstsq(S, v["rotor_speeds"].T, rcond=None)[0].T
        knots = None if v["elevator"] is None else np.linalg.lstsq(S, v["elevator"], rcond=None)[0]
        return self.layout.pack(controls, v["duration"], v["rotor_speeds"], v["states"], knots, v["elevator"])
