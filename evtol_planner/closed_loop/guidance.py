"""Guidance: the policy that turns plans and flown states into rotor-speed setpoints.

``open_loop`` streams the plan's splines. ``closed_loop`` does two things on the flown state:

- **Re-plans** at ``replan_rate_hz`` on the plan's time axis. Each re-plan starts from the
  latest flown state, with free first rotor speeds; the stream fades from the replaced plan's
  speeds into the new plan's over BLEND_S, so it has no jump. It covers the rest
  of the transition to the same terminal conditions: shrinking horizon, free final time. It is
  warm-started from the previous plan (primal-dual once a re-plan exists on the re-plan grid),
  and it is limited to ipopt.REPLAN_MAX_ITERATIONS iterations. One that fails, or does not
  converge within them, leaves the previous plan in force, and the failure is recorded.
- **Tracks** the plan in force between re-plans. This is a feedback law on the errors in
  altitude, pitch and horizontal speed against the plan's states. The lift rotors take the
  vertical force and the pitch moment (eqs 19–21 inverted through the rotor maps). The
  cruise rotor takes the horizontal force. The wing takes a share of the altitude loop
  through pitch, growing with its dynamic pressure. Without it a re-plan would be the only
  correction, at most 5 times a second and only once it converges.

The policy holds no clock and no ROS. The planner node calls it on each ``sim/state`` and
setpoint tick. The fast-mode runner (flight.py) calls it with a directly stepped simulator.
Both go through one code path.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from evtol_planner.model.atmosphere import density_kg_m3
from evtol_planner.model.dynamics import horizontal_speed_m_s, rotor_axial_speeds_m_s, rotor_edgewise_speeds_m_s
from evtol_planner.model.rotor_map_2d import planner_rotor_loads
from evtol_planner.model.pitch import elevator_limit_rad, tail_of
from evtol_planner.ocp.splines import ControlSchedule
from evtol_planner.request import PlanRequest, RequestError

EXECUTION_MODES = ("open_loop", "closed_loop")
REPLAN_INTERVALS = 10               # the re-plan grid (the nominal plan keeps its 60 intervals): the coarsest a request allows
MAX_CORRECTION_RAD_S = 60.0        # the tracking law moves a rotor at most this far from the plan's speed
REPLAN_MIN_REMAINING_S = 2.5        # no re-plan of a horizon this short: the last plan is flown out
BLEND_S = 0.6                       # a re-plan's speeds take over from the previous plan's over this long


@dataclass(frozen=True)
class TrackingGains:
    """The tracking law's gains: second-order error dynamics per loop."""

    altitude_per_s2: float = 2.0          # vertical acceleration per m of altitude error
    climb_rate_per_s: float = 2.4         # … per m/s of climb-rate error (ω = 1.4 rad/s, ζ = 0.85)
    pitch_per_s2: float = 16.0            # pitch acceleration per rad of pitch error (ω = 4 rad/s)
    pitch_rate_per_s: float = 6.4         # … per rad/s of pitch-rate error
    speed_per_s: float = 0.5              # horizontal acceleration per m/s of speed error
    wing_pitch_rad_per_m: float = 0.03    # pitch command per m of altitude error, at full wing share
    wing_pitch_rad_per_m_s: float = 0.04  # … per m/s of climb-rate error
    max_pitch_offset_rad: float = 0.1


@dataclass(frozen=True)
class GuidanceConfig:
    mode: str = "open_loop"
    replan_rate_hz: float = 5.0
    replan_intervals: int = REPLAN_INTERVALS
    tracking: bool = True                 # closed loop only
    replan_deadline_s: float = 0.5        # plan time after its state by which a re-plan must be in force
    gains: TrackingGains = field(default_factory=TrackingGains)

    def __post_init__(self):
        if self.mode not in EXECUTION_MODES:
            raise RequestError("execution_mode", self.mode, f"one of {list(EXECUTION_MODES)}")
        if not (isinstance(self.replan_rate_hz, (int, float)) and math.isfinite(self.replan_rate_hz)
                and 0.1 <= self.replan_rate_hz <= 50.0):
            raise RequestError("replan_rate_hz", self.replan_rate_hz, "[0.1, 50]")


@dataclass
class Reference:
    """A plan in force: its splines and states on the execution's time axis, from ``start_s``."""

    start_s: float
    duration_s: float
    time_s: np.ndarray          # plan points, relative to start_s
    states: np.ndarray          # (K, 6)
    schedule: ControlSchedule
    energy_j: float
    solution: object = None     # the ocp Solution, for warm starts
    blend: tuple = None         # (previous Reference, from_s): its speeds fade into these over BLEND_S

    def _own_speeds(self, t_s):
        return self.schedule(t_s - self.start_s)

    @classmethod
    def from_solution(cls, solution, start_s: float = 0.0, elevator_limit: float = np.inf) -> "Reference":
        return cls(start_s, float(solution.duration_s), np.asarray(solution.time_s), np.asarray(solution.states),
                   ControlSchedule(solution.duration_s, solution.control_points_rad_s,
                                   solution.elevator_control_points_rad,
                                   elevator_limit), float(solution.energy_j),
                   solution)

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def speeds(self, t_s: float) -> np.ndarray:
        """The plan's rotor speeds at ``t_s``; for BLEND_S after a re-plan took over, faded
        linearly from the speeds of the plan it replaced (the stream has no jump)."""
        own = self._own_speeds(t_s)
        if self.blend is None:
            return own
        previous, from_s = self.blend
        weight = np.clip(1.0 - (np.asarray(t_s, dtype=float) - from_s) / BLEND_S, 0.0, 1.0)
        if not np.any(weight):
            return own
        return own + np.reshape(weight, np.shape(weight) + (1,) * (np.ndim(own) - np.ndim(weight))) * (
            previous.speeds(t_s) - own)

    def elevator_rad(self, t_s):
        return self.schedule.elevator_rad(np.asarray(t_s, dtype=float) - self.start_s)

    def state(self, t_s: float) -> np.ndarray:
        return self.states_at(t_s, range(6))

    def states_at(self, t_s, columns) -> np.ndarray:
        """The plan's state ``columns`` at ``t_s`` (scalar or array: its shape + one axis),
        held at the plan's ends."""
        tau = np.clip(np.asarray(t_s, dtype=float) - self.start_s, 0.0, self.duration_s)
        return np.stack([np.interp(tau, self.time_s, self.states[:, i]) for i in columns], axis=-1)

    def energy_to_go_j(self, t_s: float) -> float:
        """The plan's energy over what is left of it (the re-plans' objective is the whole)."""
        return self.energy_j * max(0.0, 1.0 - (t_s - self.start_s) / self.duration_s)


@dataclass
class ReplanRecord:
    time_s: float               # execution time of the state it planned from
    latency_s: float
    status: str
    success: bool
    iterations: int
    energy_to_go_j: float
    duration_s: float


class Tracker:
    """Setpoints = the plan's rotor speeds + the tracking law's corrections (module docstring)."""

    def __init__(self, aircraft, gains: TrackingGains):
        self.aircraft, self.gains = aircraft, gains
        # the planner's maps: axial, or over (ψ, χ) with the edgewise stream (rotor_map_2d.py)
        self.loads = planner_rotor_loads(aircraft)

    def _thrust(self, group: int, omega, flow, rho):
        """T of one rotor of ``group`` at Ω in ``flow`` = (axial, edgewise) speeds, from the maps."""
        return float(self.loads(group, omega, flow[0], flow[1], rho)[0])

    def _speed_for_thrust(self, group: int, thrust_n: float, omega0: float, flow, rho: float) -> float:
        """Ω with T(Ω) = thrust at this inflow, within MAX_CORRECTION_RAD_S of ``omega0``:
        bracketed (Illinois regula falsi), so a flat T(Ω) near Ω = 0 cannot send it off."""
        limit = self.aircraft.limits.rotor_speed_max_rad_s
        lo, hi = max(0.0, omega0 - MAX_CORRECTION_RAD_S), min(limit, omega0 + MAX_CORRECTION_RAD_S)
        f_lo = self._thrust(group, lo, flow, rho) - thrust_n
        f_hi = self._thrust(group, hi, flow, rho) - thrust_n
        if f_lo >= 0:
            return lo
        if f_hi <= 0:
            return hi
        side = 0
        for _ in range(30):
            mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
            f_mid = self._thrust(group, mid, flow, rho) - thrust_n
            if abs(f_mid) < 1e-3 * max(abs(thrust_n), 10.0) or hi - lo < 1e-3:
                return mid
            if f_mid < 0:
                lo, f_lo = mid, f_mid
                if side == -1:
                    f_hi *= 0.5
                side = -1
            else:
                hi, f_hi = mid, f_mid
                if side == 1:
                    f_lo *= 0.5
                side = 1
        return 0.5 * (lo + hi)

    def setpoint(self, ref: Reference, t_s: float, state, omega_ref, lead_s: float = 0.0) -> np.ndarray:
        """The corrected speeds for the errors of ``state`` (flown at ``t_s``) against ``ref``,
        the altitude and pitch errors predicted ``lead_s`` ahead with their rates: the
        correction is flown that much later (the ROS sim's jitter buffer and the transport)."""
        ac, k = self.aircraft, self.gains
        x = np.asarray(state, dtype=float)
        r = ref.state(t_s)
        climb = lambda s: s[0] * math.sin(s[2]) - s[1] * math.cos(s[2])
        e_h, e_hd = r[5] - x[5], climb(r) - climb(x)
        e_h += e_hd * lead_s
        e_u = float(horizontal_speed_m_s(r[0], r[1], r[2]) - horizontal_speed_m_s(x[0], x[1], x[2]))
        share = min(max(x[0] / max(ac.mission.final_speed_m_s, 1.0), 0.0), 1.0) ** 2   # the wing's share
        theta_cmd = r[2] + float(np.clip(share * (k.wing_pitch_rad_per_m * e_h + k.wing_pitch_rad_per_m_s * e_hd),
                                         -k.max_pitch_offset_rad, k.max_pitch_offset_rad))
        n = ac.lift_rotors_per_group
        force_up = ac.mass_kg * (k.altitude_per_s2 * e_h + k.climb_rate_per_s * e_hd)
        e_theta = theta_cmd - x[2] + (r[3] - x[3]) * lead_s
        moment = ac.pitch_inertia_kg_m2 * (k.pitch_per_s2 * e_theta + k.pitch_rate_per_s * (r[3] - x[3]))
        force_x = ac.mass_kg * k.speed_per_s * e_u
        l1, l2 = ac.front_arm_m, ac.rear_arm_m
        a = force_up / (2 * n)                                  # eqs 20–21 solved for ΔT₁ = a + b, ΔT₂ = a − b
        b = (moment / n - a * (l1 - l2)) / (l1 + l2)
        rho = float(density_kg_m3(x[5]))
        flows = list(zip(rotor_axial_speeds_m_s(x[0], x[1]), rotor_edgewise_speeds_m_s(x[0], x[1])))
        out = np.array(omega_ref, dtype=float)
        thrust = [self._thrust(g, out[g], flows[g], rho) for g in range(3)]
        targets = [thrust[0] + a + b, thrust[1] + a - b, thrust[2] + force_x]
        # the moment first: where a lift rotor would leave its range (it cannot pull down, and
        # the correction is bounded), both give up vertical force equally and keep their
        # difference (in wing-borne flight pitch is what steers the altitude)
        limit = ac.limits.rotor_speed_max_rad_s
        t_max = [self._thrust(g, min(limit, out[g] + MAX_CORRECTION_RAD_S), flows[g], rho) for g in (0, 1)]
        t_min = [max(0.0, self._thrust(g, max(0.0, out[g] - MAX_CORRECTION_RAD_S), flows[g], rho)) for g in (0, 1)]
        down = min(0.0, t_max[0] - targets[0], t_max[1] - targets[1])     # ≤ 0: over the top
        up = max(0.0, t_min[0] - targets[0], t_min[1] - targets[1])       # ≥ 0: under the bottom
        shift = max(down if down < 0.0 else up, -min(targets[0], targets[1]))   # never below 0 N
        targets[0] += shift
        targets[1] += shift
        for g in range(3):
            out[g] = self._speed_for_thrust(g, max(targets[g], 0.0), out[g], flows[g], rho)
        return np.clip(out, 0.0, ac.limits.rotor_speed_max_rad_s)


def solve_replan(cache, request, previous, elapsed_s, multipliers=None, max_iterations=None, should_stop=None):
    """One re-plan: ``request`` from the flown state, warm-started from ``previous`` (the plan
    in force, an ocp Solution) shifted by ``elapsed_s``, and from ``multipliers`` when they
    belong to the re-plan grid. → the Solution (its status, success and iterations say how
    the solve ended)."""
    from evtol_planner.ocp import ipopt
    problem = cache.get(request)
    z0 = problem.shifted(previous, elapsed_s)
    warm_dual = multipliers is not None and previous.request.intervals == request.intervals
    sol = problem.solve(request, initial_z=z0, should_stop=should_stop, max_iterations=max_iterations,
                        policy=ipopt.REPLAN_PRIMAL_DUAL_POLICY if warm_dual else ipopt.REPLAN_POLICY,
                        initial_multipliers=multipliers if warm_dual else None)
    return sol


class Guidance:
    """One execution: the plan in force, the re-plans, and the setpoints (module docstring)."""

    def __init__(self, cache, request: PlanRequest, solution, config: GuidanceConfig = GuidanceConfig()):
        self.cache, self.request, self.config = cache, request, config
        self.aircraft = cache.aircraft
        self.reference = Reference.from_solution(solution, 0.0, elevator_limit_rad(self.aircraft))
        self.references = [self.reference]
        self.replans: list[ReplanRecord] = []
        self.tracker = Tracker(self.aircraft, config.gains) if config.mode == "closed_loop" and config.tracking else None
        self._last_replan_index = 0
        self._multipliers = None                   # of the last re-plan (the re-plan grid)
        # an aircraft with a tail flies with its pitch stability augmentation (in either mode:
        # it is part of the vehicle, model/pitch_hold.py), on the plan's pitch
        self.holds_pitch = tail_of(self.aircraft) is not None

    @property
    def closed_loop(self) -> bool:
        return self.config.mode == "closed_loop"

    @property
    def end_s(self) -> float:
        return self.reference.end_s

    def setpoint(self, t_s: float, state=None, state_time_s=None) -> np.ndarray:
        """The rotor speeds to fly at execution time ``t_s`` given the latest flown state
        (flown at ``state_time_s``, default ``t_s``: its errors are taken against the plan there)."""
        omega = self.reference.speeds(t_s)
        if self.tracker is None or state is None or t_s >= self.end_s:
            return omega
        state_time = t_s if state_time_s is None else state_time_s
        return self.tracker.setpoint(self.reference, state_time, state, omega, lead_s=max(0.0, t_s - state_time))

    def elevator_rad(self, t_s: float) -> float:
        """The plan's elevator at ``t_s`` (0 without a tail). The aircraft's pitch hold adds its
        feedback in the simulator, at its physics rate, toward ``pitch_reference``."""
        return float(self.reference.elevator_rad(t_s))

    def pitch_reference(self, t_s):
        """(θ [rad], q [rad/s]) of the plan at ``t_s`` (an array of times: one row each; after
        the plan's end, its end), which an aircraft with a tail holds with its pitch
        augmentation (model/pitch_hold.py, flown by evtol_planner/sim/simulator.py); None without a tail."""
        return self.reference.states_at(t_s, (2, 3)) if self.holds_pitch else None

    def replan_due(self, t_s: float) -> bool:
        """True once per re-plan period on the execution's time axis, while enough is left."""
        if not self.closed_loop or self.end_s - t_s < REPLAN_MIN_REMAINING_S:
            return False
        index = int(math.floor(t_s * self.config.replan_rate_hz + 1e-9))
        if index > self._last_replan_index:
            self._last_replan_index = index
            return True
        return False

    def replan_request(self, state, elevator_rad=None) -> PlanRequest:
        """The re-plan's request: the same target, from ``state`` and (with a tail)
        ``elevator_rad``. Its first rotor speeds are free: the flown state may need other
        thrust than the plan's there (pinned to the plan's, 7 of 33 failed re-plans under the
        5 m/s gust were infeasible), and the stream fades into them (Reference.speeds)."""
        from evtol_planner.request import INITIAL_STATE_RANGES, resolve_request
        x = np.asarray(state, dtype=float)
        values = {"initial_u_m_s": x[0], "initial_w_m_s": x[1], "initial_theta_rad": x[2], "initial_q_rad_s": x[3],
                  "initial_altitude_offset_m": x[5] - self.request.altitude_m}
        values = {k: float(np.clip(v, *INITIAL_STATE_RANGES[k])) for k, v in values.items()}
        values["initial_u_m_s"] = max(values["initial_u_m_s"], 1e-3)     # not the hover-trim default
        # the spline size by the config's rule on the re-plan grid (request.default_control_points:
        # at most a knot per interval), as the nominal plan has it on its own grid
        return resolve_request(replace(self.request, intervals=self.config.replan_intervals, transcription="collocation",
                                       num_control_points=0,
                                       initial_elevator_rad=elevator_rad,
                                       **values), self.aircraft)

    def replan(self, t_s: float, state, should_stop=None, max_iterations=None, solver=None) -> tuple:
        """Solves the re-plan from the state flown at ``t_s`` and the plan's rotor speeds there
        (the tracking correction stays on top of them: the reference continues without a
        jump); returns (record, solution or None). Does not change the plan in force:
        ``accept`` does. ``solver``: a function with solve_replan's arguments after the cache
        that runs it elsewhere (the planner node's worker process); default: here."""
        t0 = time.perf_counter()
        try:
            elevator = float(self.reference.elevator_rad(t_s)) if tail_of(self.aircraft) is not None else None
            req = self.replan_request(state, elevator)
            args = (req, self.reference.solution, t_s - self.reference.start_s, self._multipliers, max_iterations)
            sol = solver(*args) if solver is not None else solve_replan(self.cache, *args, should_stop=should_stop)
            status, ok, iterations = sol.status, bool(sol.success), sol.iterations
        except Exception as exc:                # a re-plan failure never ends the flight
            sol, status, ok, iterations = None, f"error: {exc}", False, 0
        latency = time.perf_counter() - t0
        record = ReplanRecord(t_s, latency, status, ok, iterations,
                              float(sol.energy_j) if ok else self.reference.energy_to_go_j(t_s),
                              float(sol.duration_s) if ok else self.end_s - t_s)
        return record, (sol if ok else None)

    def accept(self, record: ReplanRecord, solution, now_s=None) -> bool:
        """Records the re-plan; a successful one becomes the plan in force from its start time,
        unless it arrives (at execution time ``now_s``) later than ``replan_deadline_s`` after
        the state it planned from: then it is late, recorded as failed."""
        if solution is not None and now_s is not None and now_s - record.time_s > self.config.replan_deadline_s:
            record = replace(record, status=f"late: in force {now_s - record.time_s:.2f} s after its state "
                                            f"(deadline {self.config.replan_deadline_s} s)", success=False)
            solution = None
        self.replans.append(record)
        if solution is None:
            return False
        previous = self.reference
        self.reference = Reference.from_solution(solution, record.time_s, elevator_limit_rad(self.aircraft))
        if previous.blend is not None and self.reference.start_s >= previous.blend[1] + BLEND_S:
            previous = replace(previous, blend=None)           # its own fade is over: no chain
        self.reference.blend = (previous, record.time_s if now_s is None else now_s)
        self.references.append(self.reference)
        self._multipliers = solution.multipliers
        return True

    def summary(self) -> dict:
        lat = np.array([r.latency_s for r in self.replans]) if self.replans else np.zeros(0)
        pct = (lambda q: float(np.percentile(lat, q))) if lat.size else (lambda q: None)
        return {"replans": len(self.replans), "failed_replans": sum(not r.success for r in self.replans),
                "replan_latency_s": {"p50": pct(50), "p95": pct(95), "max": float(lat.max()) if lat.size else None}}
