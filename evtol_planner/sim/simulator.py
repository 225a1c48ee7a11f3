"""Fixed-step simulator over the numeric model (no ROS here): classic RK4 of eqs 1–6 plus
the energy state (eq 24), rotor speeds held constant over a step (zero-order hold)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evtol_planner.model.aircraft import Aircraft, ModelOutputs, evaluate_model, hover_trim
from evtol_planner.model.bem import propeller_root_cells, station_geometry
from evtol_planner.model.dynamics import rotor_axial_speeds_m_s

from evtol_planner.model.environment import Environment
from evtol_planner.model.pitch import elevator_limit_rad, tail_of
from evtol_planner.model.pitch_hold import PitchHold
from evtol_planner.model.wind import air_relative_velocity_m_s

from evtol_planner.sim.disturbances import Disturbance, DisturbanceField
from evtol_planner.sim.edgewise_kernel import EDGEWISE_INFLOWS, EdgewiseStepper
from evtol_planner.sim.kernel import CAREFUL_NEWTON_ITERATIONS, RESIDUAL_TOL, StepKernel, phi_vector
from evtol_planner.sim.setpoints import validate_elevator, validate_setpoint

CAREFUL_STEPS_AFTER_FAILURE = 16    # single careful steps after the fast kernel failed (a fold near)
BATCH_STEPS = 8                     # steps per batched kernel call (step_many)
PIECES_REFRESH_MARGIN_RAD = 0.002   # refresh the polar pieces once α comes this close to their edge


def _model_outputs(out, slices, column=0) -> ModelOutputs:
    """ModelOutputs of one step (``column`` of a batch) from a kernel's output buffer."""
    def part(name, size):
        return out[slices[name]][size * column:size * (column + 1)]
    ydot = part("ydot", 7)
    return ModelOutputs(derivative=ydot[:6], power_w=float(ydot[6]), rotor_power_w=part("power", 3),
                        rotor_thrust_n=part("thrust", 3), rotor_torque_nm=part("torque", 3),
                        alpha_rad=float(part("alpha", 1)[0]), lift_n=float(part("lift", 1)[0]), phi_rad=None)


@dataclass
class SimState:
    time_s: float
    state: np.ndarray      # u, w, θ, q, x, h
    energy_j: float


class Simulator:
    """RK4 over the numeric model. With ``compiled`` (the default) a step runs as compiled C
    (evtol_planner/sim/kernel.py: Newton on the BEM angles from predicted ones, the table polar as its
    exact local spline pieces); a step the kernels do not converge is redone with the bracketed
    numeric solve (counted in ``fallback_steps``). In edgewise flow (``rotor_flow``) the
    compiled step is edgewise_kernel.py's, with the annulus inflow ``edgewise_inflow``:
    "dynamic" (states with the apparent mass of Pitt–Peters's uniform mode) or "quasi_steady"
    (solved at every stage, as the numeric model)."""

    def __init__(self, aircraft: Aircraft, step_s: float = 1 / 200, altitude_m=None, compiled: bool = True,
                 disturbance: Disturbance | None = None, edgewise_inflow: str = "dynamic"):
        if not 0 < step_s <= 0.1:
            raise ValueError(f"field 'step_s' = {step_s} is outside the allowed range (0, 0.1]")
        if edgewise_inflow not in EDGEWISE_INFLOWS:
            raise ValueError(f"field 'edgewise_inflow' = {edgewise_inflow!r} must be one of {list(EDGEWISE_INFLOWS)}")
        self.aircraft = aircraft
        self.step_s = step_s
        self.altitude_m = altitude_m
        self.disturbance = disturbance or Disturbance()
        # rotors in edgewise flow: the azimuthal BEM's compiled step (edgewise_kernel.py), its
        # inflow dynamic or quasi-steady (``edgewise_inflow``; the numeric model's: quasi-steady)
        self._edgewise = aircraft.rotor_flow == "edgewise"
        self._edgewise_steps = EdgewiseStepper(aircraft, edgewise_inflow) if compiled and self._edgewise else None
        self._kernel = self._careful_kernel = None
        self._batch = None
        if compiled and not self._edgewise:
            self._kernel = StepKernel(aircraft)
            self._careful_kernel = StepKernel(aircraft, CAREFUL_NEWTON_ITERATIONS)
            self._batch = StepKernel(aircraft, batch_steps=BATCH_STEPS)
        self.fallback_steps = 0       # steps the compiled kernels did not converge: numeric
        self.retried_steps = 0        # kernel attempts that did not converge
        self.reseeded_steps = 0       # steps a kernel flew from freshly found canonical roots
        self.unconverged_steps = 0    # numeric steps in edgewise flow whose annulus balances were not all met
        self.pitch_hold = PitchHold() if tail_of(aircraft) is not None else None    # the vehicle's pitch augmentation
        omega_hover = hover_trim(aircraft, float(aircraft.initial_state(altitude_m)[5]))[0]
        self.hover_speeds_rad_s = np.array([omega_hover, omega_hover, 0.0])     # lift at hover trim, cruise stopped
        self.reset()

    def reset(self, disturbance: Disturbance | None = None):
        """Back to the initial near-hover state at time 0, the lift rotors at hover trim; the
        disturbances start over (with ``disturbance``: that one from now on)."""
        if disturbance is not None:
            self.disturbance = disturbance
        state = self.aircraft.initial_state(self.altitude_m)
        self.field = DisturbanceField(self.disturbance, self.step_s, float(state[5]))
        self.env = self.field.environments(0.0)[:, 0]     # the last step's environment
        self.sim = SimState(0.0, state, 0.0)
        self.speeds = self.hover_speeds_rad_s.copy()
        self.elevator_rad = 0.0
        self._phi = None              # inflow angles, the kernel's (node) order
        self._pieces = None
        self._phi_rate = 0.0
        self._careful_steps_left = 0
        self._kernel_outputs = None   # the last accepted kernel step's outputs (ModelOutputs on demand)
        if self._edgewise_steps is not None:
            self._edgewise_steps.z = None
        self._last_outputs: ModelOutputs = evaluate_model(self.aircraft, self.sim.state, self.speeds,
                                                          environment=self._environment(), elevator_rad=0.0)

    def set_disturbance(self, disturbance: Disturbance):
        """From now on the world has ``disturbance``; its gust and turbulence times stay on the
        sim's clock (since start or reset)."""
        self.disturbance = disturbance
        self.field = DisturbanceField(disturbance, self.step_s, float(self.sim.state[5]))

    @property
    def last_outputs(self) -> ModelOutputs:
        """Model outputs at the start of the last step (ẋ, powers, loads, α, lift)."""
        if self._kernel_outputs is not None:
            self._last_outputs = _model_outputs(self._kernel_outputs, self._kernel.out_slices)
            self._kernel_outputs = None
        return self._last_outputs

    def set_rotor_speeds(self, speeds_rad_s, elevator_rad=None):
        """The rotor speeds (and the elevator, if given) flown from the next step on."""
        self.speeds = validate_setpoint(speeds_rad_s, self.aircraft.limits.rotor_speed_max_rad_s)
        if elevator_rad is not None:
            self.elevator_rad = validate_elevator(elevator_rad, self.aircraft)

    def _environment(self):
        e = self.env
        return Environment(e[0], e[1], e[2], tuple(e[3:6]), tuple(e[6:9]))

    def _next_environments(self, n: int) -> np.ndarray:
        """The environments of the next ``n`` steps (9 × n), turbulence advanced."""
        return self.field.environments(self.sim.time_s + self.step_s * np.arange(n))

    @property
    def wind_m_s(self):
        """(W_x, W_h) of the last step."""
        return float(self.env[0]), float(self.env[1])

    def _phi_structured(self):
        if self._phi is None or self._edgewise:
            return self._phi
        n_l = self.aircraft.lift_rotor.num_evaluated
        return self._phi[:2 * n_l].reshape(2, n_l), self._phi[2 * n_l:]

    def _rhs(self, y):
        # the previous evaluation's inflow angles make each bracketed search start tight
        out = evaluate_model(self.aircraft, y[:6], self.speeds, phi_guess=self._phi_structured(),
                             environment=self._environment(), elevator_rad=self.elevator_rad)
        self._phi = out.phi_rad if self._edgewise else phi_vector(out.phi_rad)
        return np.append(out.derivative, out.power_w), out

    def step(self) -> None:
        """One RK4 step of length step_s, by the first of these that converges: the fast
        compiled kernel; the careful one (more Newton iterations); the careful one started in
        the canonical root's scan cell at the step's start, accepted only if its Newton
        stayed there (a stalled section whose root vanished moves to the canonical root); the
        same in the cells one step ahead along the last ẋ, accepted if the step ended there (a
        root that vanishes within the step); the careful one from the bracketed solve's
        angles; the numeric RK4 with a bracketed solve in every stage. The outputs at the
        step's start are ``last_outputs``."""
        self.env = self._next_environments(1)[:, 0]
        if self._edgewise_steps is not None:
            self._edgewise_step()
            return
        if self._kernel is not None:
            attempts = ((self._kernel, None), (self._careful_kernel, None),
                        (self._careful_kernel, "cells"), (self._careful_kernel, "cells_ahead"),
                        (self._careful_kernel, "bracketed"))
            if self._careful_steps_left > 0:      # a fold is near: the fast kernel would fail
                self._careful_steps_left -= 1
                attempts = attempts[1:]
            for kernel, reseed in attempts:
                cells = None
                if reseed in ("cells", "cells_ahead"):
                    cells = self._canonical_cells(ahead=reseed == "cells_ahead")
                    if cells is None:
                        continue
                    self._phi = 0.5 * (cells[0] + cells[1])
                elif reseed == "bracketed" or self._phi is None:
                    self._rhs(np.append(self.sim.state, self.sim.energy_j))   # the canonical root
                if reseed:
                    self._phi_rate, self._pieces = 0.0, None
                if self._kernel_step(kernel, cells, check="phi" if reseed == "cells_ahead" else "phi_start"):
                    self.reseeded_steps += reseed is not None
                    return
                self.retried_steps += 1
                self._careful_steps_left = CAREFUL_STEPS_AFTER_FAILURE
            self.fallback_steps += 1
        self._pieces = None
        self._phi_rate = 0.0
        self._numeric_step()

    def _edgewise_step(self):
        """The compiled edgewise step (edgewise_kernel.EdgewiseStepper) from the inflow it
        carries; where it does not converge (an annulus's solution vanished in a fold), the
        same from the numeric model's inflow at the step's start (its solution branch:
        ``reseeded_steps``); else the numeric step, after which the stepper starts again from
        its inflow."""
        stepper = self._edgewise_steps
        y = np.append(self.sim.state, self.sim.energy_j)
        carried = stepper.z is not None
        result = stepper.step(y, self.speeds, self.step_s, self.env, self.elevator_rad) if carried else None
        if result is None:
            self._rhs(y)
            stepper.seed(self._phi)
            result = stepper.step(y, self.speeds, self.step_s, self.env, self.elevator_rad)
            self.reseeded_steps += carried and result is not None
        if result is None:
            self.fallback_steps += 1
            self._numeric_step()
            stepper.seed(self._phi)
            return
        self.sim = SimState(self.sim.time_s + self.step_s, result["y_next"][:6], float(result["y_next"][6]))
        self._kernel_outputs = None
        self._last_outputs = stepper.model_outputs(result)
        self._phi = self._last_outputs.phi_rad

    def _canonical_cells(self, ahead=False):
        """(lo, hi) per station (node order): the scan cell holding the canonical BEM root at
        the current state and speeds (``ahead``: at the state one step on along the last ẋ,
        for a root that vanishes within the step), or None where a station has no root on
        (0, π/2)."""
        state = self.sim.state
        if ahead:
            state = state + self.step_s * self.last_outputs.derivative[:6]
        u, w, theta = state[0], state[1], state[2]
        vx_front, vx_rear, vx_cruise = rotor_axial_speeds_m_s(
            *air_relative_velocity_m_s(u, w, theta, self.env[0], self.env[1]))
        lo, hi = [], []
        for rotor, omega, vx in ((self.aircraft.lift_rotor, self.speeds[:2], np.array([vx_front, vx_rear])),
                                 (self.aircraft.cruise_rotor, self.speeds[2], vx_cruise)):
            first_lo, first_hi, found, _ = propeller_root_cells(omega, vx, rotor, station_geometry(rotor))
            if not np.all(found):
                return None
            lo.append(np.ravel(first_lo))
            hi.append(np.ravel(first_hi))
        return np.concatenate(lo), np.concatenate(hi)

    def step_many(self, speeds_rad_s, elevator_rad=None, pitch_reference=None) -> None:
        """len(speeds_rad_s) steps, step k flown at rotor speeds speeds_rad_s[k] and elevator
        elevator_rad[k] (None: the current elevator held), each validated as by
        set_rotor_speeds. The same steps as that many ``step`` calls, run BATCH_STEPS at a
        time in one compiled call where they converge (the per-call Python cost is then
        shared); ``last_outputs`` belong to the last step.

        ``pitch_reference`` ((n, 2): the plan's θ [rad] and q [rad/s] at each step, NaN where a
        setpoint carries none) makes an aircraft with a tail fly its pitch hold: each of those
        steps flies ``held_elevator_rad`` of its elevator, on the state at the step's start,
        and runs on its own (the feedback is not known before the step)."""
        speeds = np.asarray(speeds_rad_s, dtype=float).reshape(-1, 3)
        limit = self.aircraft.limits.rotor_speed_max_rad_s
        bad = ~(np.isfinite(speeds) & (speeds >= 0) & (speeds <= limit)).all(axis=1)
        if bad.any():
            validate_setpoint(speeds[np.argmax(bad)], limit)    # raises, naming the rotor and the range
        if elevator_rad is None:
            elevators = np.full(len(speeds), self.elevator_rad)
        else:
            elevators = np.broadcast_to(np.asarray(elevator_rad, dtype=float).ravel(), (len(speeds),))
            bad = ~(np.abs(elevators) <= elevator_limit_rad(self.aircraft))
            if bad.any():
                validate_elevator(elevators[np.argmax(bad)], self.aircraft)     # raises, naming the range
        held = self._pitch_references(pitch_reference, len(speeds))
        done = 0
        while done < len(speeds):
            if (self._batch is not None and self._phi is not None and len(speeds) - done >= BATCH_STEPS
                    and self._careful_steps_left == 0 and not held[done:done + BATCH_STEPS].any()):
                accepted = self._batch_steps(speeds[done:done + BATCH_STEPS], elevators[done:done + BATCH_STEPS])
                done += accepted
                if accepted:
                    continue
            self.speeds = speeds[done].copy()
            self.elevator_rad = (self.held_elevator_rad(elevators[done], *pitch_reference[done]) if held[done]
                                 else float(elevators[done]))
            self.step()
            done += 1

    def _pitch_references(self, pitch_reference, n: int) -> np.ndarray:
        """(n,) bool: the steps that fly the pitch hold; refuses a reference for a tailless
        aircraft and a half-given or infinite one."""
        if pitch_reference is None:
            return np.zeros(n, dtype=bool)
        refs = np.asarray(pitch_reference, dtype=float)
        if refs.shape != (n, 2):
            raise ValueError(f"field 'pitch_reference' has shape {refs.shape}, must be ({n}, 2)")
        given = np.isfinite(refs)
        if np.any(given[:, 0] != given[:, 1]) or np.any(np.isinf(refs)):
            raise ValueError("field 'pitch_reference' must hold a finite θ and q per step, or NaN for both")
        held = given[:, 0]
        if held.any() and self.pitch_hold is None:
            raise ValueError(f"field 'pitch_reference' needs a tail: '{self.aircraft.name}' has none")
        return held

    def held_elevator_rad(self, planned_rad: float, pitch_ref_rad: float, pitch_rate_ref_rad_s: float) -> float:
        """The elevator the pitch hold flies from the current state: ``planned_rad`` plus its
        feedback toward the reference θ and q (model/pitch_hold.py), within the elevator limit."""
        return self.pitch_hold.elevator_rad(self.aircraft, self.sim.state, (0.0, 0.0, pitch_ref_rad, pitch_rate_ref_rad_s),
                                            planned_rad)

    def _batch_steps(self, speeds, elevators) -> int:
        """Up to BATCH_STEPS steps in one call; returns how many converged (those are kept)."""
        kernel, so = self._batch, self._batch.out_slices
        t_start, field_state = self.sim.time_s, self.field.snapshot()
        envs = self._next_environments(BATCH_STEPS)
        self._load_inputs(kernel, speeds.T.ravel(order="F"), envs.ravel(order="F"), elevators)
        self._load_pieces(kernel)
        out = kernel.run()
        n = BATCH_STEPS
        ok = (out[so["margin"]] >= 0) & (out[so["residual"]] < RESIDUAL_TOL)
        ok &= np.isfinite(out[so["y_next"]].reshape(n, 7)).all(axis=1) & np.isfinite(out[so["phi"]].reshape(n, -1)).all(axis=1)
        accepted = n if ok.all() else int(np.argmin(ok))
        if accepted < n:
            self._careful_steps_left = CAREFUL_STEPS_AFTER_FAILURE
            # the steps not taken get their environments again (turbulence replayed from here)
            self.field.restore(field_state, t_start, accepted)
        if accepted == 0:
            return 0
        self.env = envs[:, accepted - 1]
        out = out.copy()
        last = accepted - 1
        col = lambda name, size: out[so[name]][size * last:size * (last + 1)]
        self._phi, self._phi_rate = col("phi", kernel.n_phi), col("phi_rate", kernel.n_phi)
        if out[so["margin"]][last] < PIECES_REFRESH_MARGIN_RAD:
            self._pieces = None
        y_next = col("y_next", 7)
        self.speeds, self.elevator_rad = speeds[last].copy(), float(elevators[last])
        self.sim = SimState(self.sim.time_s + accepted * self.step_s, y_next[:6], float(y_next[6]))
        self._kernel_outputs = None
        self._last_outputs = _model_outputs(out, so, last)
        return accepted

    def _kernel_step(self, kernel, cells=None, check="phi_start") -> bool:
        """The step by ``kernel``; False (state unchanged) when it did not converge, or, with
        ``cells``, when its angles ``check`` (those at the step's start, or at its end:
        "phi") did not converge inside them."""
        inputs, si, so = kernel.inputs, kernel.in_slices, kernel.out_slices
        self._load_inputs(kernel, self.speeds, self.env, self.elevator_rad)
        for _ in range(2):      # a second try with the pieces where the first one ended
            self._load_pieces(kernel)
            out = kernel.run()
            margin = out[so["margin"]][0]
            if margin >= 0 and out[so["residual"]][0] < RESIDUAL_TOL and np.isfinite(out).all():
                if cells is not None:
                    angles = out[so[check]]
                    if not np.all((angles >= cells[0]) & (angles <= cells[1])):
                        return False    # not the canonical root
                out = out.copy()
                self._kernel_outputs = out
                self._phi, self._phi_rate = out[so["phi"]], out[so["phi_rate"]]
                if margin < PIECES_REFRESH_MARGIN_RAD:
                    self._pieces = None     # near the edge of its pieces: refresh before it fails
                y_next = out[so["y_next"]]
                self.sim = SimState(self.sim.time_s + self.step_s, y_next[:6], float(y_next[6]))
                return True
            self._pieces = None
            if margin >= 0 or not np.isfinite(out[so["phi"]]).all():
                return False        # Newton, not the pieces
            inputs[si["phi"]] = out[so["phi"]]
        return False

    def _load_inputs(self, kernel, omega, env, elevator):
        """State, rotor speeds, environments and elevator (one step's or a batch's), angles,
        dΦ/dt and h into ``kernel``."""
        inputs, si = kernel.inputs, kernel.in_slices
        y_in = inputs[si["y"]]
        y_in[:6], y_in[6] = self.sim.state, self.sim.energy_j
        inputs[si["omega"]] = omega
        inputs[si["phi"]] = self._phi
        inputs[si["phi_rate"]] = self._phi_rate
        inputs[si["h"]] = self.step_s
        inputs[si["env"]] = env
        inputs[si["elevator"]] = elevator

    def _load_pieces(self, kernel):
        """The polar pieces for the angles in ``kernel``'s input, computed when stale and
        copied only when the buffer does not hold them already."""
        if self._pieces is None:
            self._pieces = kernel.pieces(kernel.inputs[kernel.in_slices["phi"]])
        if kernel.pieces_held is not self._pieces:
            kernel.inputs[kernel.in_slices["pieces"]] = self._pieces
            kernel.pieces_held = self._pieces

    def _numeric_step(self):
        h = self.step_s
        y = np.append(self.sim.state, self.sim.energy_j)
        k1, out = self._rhs(y)
        k2, out2 = self._rhs(y + 0.5 * h * k1)
        k3, out3 = self._rhs(y + 0.5 * h * k2)
        k4, out4 = self._rhs(y + h * k3)
        # the edgewise BEM can leave an annulus unsolved (edgewise_rotor_loads' ``converged``):
        # the step is flown on its loads, and counted
        self.unconverged_steps += any(o.converged is not None and not np.all(o.converged)
                                      for o in (out, out2, out3, out4))
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.sim = SimState(self.sim.time_s + h, y[:6], float(y[6]))
        self._kernel_outputs, self._last_outputs = None, out
