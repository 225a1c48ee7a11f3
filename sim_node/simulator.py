"""Fixed-step simulator over the numeric model (no ROS here): classic RK4 of eqs 1–6 plus
the energy state (eq 24), rotor speeds held constant over a step (zero-order hold)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evtol_planner.model.aircraft import Aircraft, ModelOutputs, evaluate_model


class SetpointError(ValueError):
    pass


def validate_setpoint(speeds_rad_s, max_rad_s: float):
    """Rejects NaN/inf, negative or absurd rotor speeds, naming the rotor and the range."""
    names = ("lift_front_rad_s", "lift_rear_rad_s", "cruise_rad_s")
    for name, value in zip(names, speeds_rad_s):
        if not math.isfinite(value):
            raise SetpointError(f"field '{name}' = {value!r} is not finite; allowed range [0, {max_rad_s}]")
        if value < 0 or value > max_rad_s:
            raise SetpointError(f"field '{name}' = {value!r} is outside the allowed range [0, {max_rad_s}]")
    return np.array(speeds_rad_s, dtype=float)


@dataclass
class SimState:
    time_s: float
    state: np.ndarray      # u, w, θ, q, x, h
    energy_j: float


class Simulator:
    def __init__(self, aircraft: Aircraft, step_s: float = 1 / 200, altitude_m=None):
        if not 0 < step_s <= 0.1:
            raise ValueError(f"field 'step_s' = {step_s} is outside the allowed range (0, 0.1]")
        self.aircraft = aircraft
        self.step_s = step_s
        self.altitude_m = altitude_m
        self.reset()

    def reset(self):
        self.sim = SimState(0.0, self.aircraft.initial_state(self.altitude_m), 0.0)
        self.speeds = np.zeros(3)
        self._phi = None
        self.last_outputs: ModelOutputs = evaluate_model(self.aircraft, self.sim.state, self.speeds)

    def set_rotor_speeds(self, speeds_rad_s):
        self.speeds = validate_setpoint(speeds_rad_s, self.aircraft.limits.rotor_speed_max_rad_s)

    def _rhs(self, y):
        # the previous evaluation's inflow angles make each bracketed search start tight
        out = evaluate_model(self.aircraft, y[:6], self.speeds, phi_guess=self._phi)
        self._phi = out.phi_rad
        return np.append(out.derivative, out.power_w), out

    def step(self) -> ModelOutputs:
        """One RK4 step of length step_s."""
        h = self.step_s
        y = np.append(self.sim.state, self.sim.energy_j)
        k1, out = self._rhs(y)
        k2, _ = self._rhs(y + 0.5 * h * k1)
        k3, _ = self._rhs(y + 0.5 * h * k2)
        k4, _ = self._rhs(y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.sim = SimState(self.sim.time_s + h, y[:6], float(y[6]))
        self.last_outputs = out
        return out
