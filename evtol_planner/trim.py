"""Steady level cruise trim with the lift rotors stopped: the pitch attitude θ, the elevator δ_e
and the cruise rotor speed Ω_c at which eqs 1, 2 and 4 are in equilibrium,

    u̇ = 0,  ẇ = 0,  q̇ = 0      at  u = V cos θ,  w = V sin θ,  q = 0,  Ω_lift = 0,

(level flight: the flight path is horizontal, so α = θ). The full numeric model
(model.aircraft.evaluate_model: BEM of the cruise rotor, the wing, the tail and every moment of
model/pitch.py) is solved by bounded least squares; a trim exists when the residual vanishes
inside the elevator's and the rotor's ranges and the cruise power is within its limit. An
aircraft without a tail has no elevator: θ and Ω_c alone balance the forces, and the moment
must vanish by itself.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .model.aircraft import Aircraft, evaluate_model
from .model.atmosphere import density_kg_m3
from .model.dynamics import RotorForces, state_derivative
from .model.pitch import tail_of
from .request import RequestError

SPEED_RANGE_M_S = (5.0, 150.0)
THETA_RANGE_RAD = (-0.5, 0.5)
RESIDUAL_TOL = 1e-7          # of the accelerations over g and of q̇ over g / (mean chord)


class TrimError(ValueError):
    """No trim exists at the requested point; the message says what runs out."""


@dataclass(frozen=True)
class Trim:
    speed_m_s: float
    theta_rad: float
    elevator_rad: float
    cruise_rotor_speed_rad_s: float
    cruise_power_w: float
    cruise_thrust_n: float
    wing_lift_n: float
    tail_lift_n: float
    residual: float
    pitch_stiffness_nm_per_rad: float    # ∂M/∂α at the trim, θ and the controls held: < 0 is statically stable

    def to_dict(self) -> dict:
        return asdict(self)


def _state(speed, theta, altitude):
    return np.array([speed * np.cos(theta), speed * np.sin(theta), theta, 0.0, 0.0, altitude])


def cruise_trim(aircraft: Aircraft, speed_m_s: float, altitude_m: float | None = None) -> Trim:
    """The trim at ``speed_m_s`` (module docstring); raises TrimError where none exists."""
    from scipy.optimize import least_squares

    lo, hi = SPEED_RANGE_M_S
    if not (isinstance(speed_m_s, (int, float)) and np.isfinite(speed_m_s) and lo <= speed_m_s <= hi):
        raise RequestError("--speed-m-s", speed_m_s, f"[{lo}, {hi}]")
    h = aircraft.mission.altitude_m if altitude_m is None else altitude_m
    balance = aircraft.balance
    tail = tail_of(aircraft)
    g = aircraft.gravity_m_s2
    chord = balance.wing_mean_chord_m if balance is not None else 1.0
    omega_max = aircraft.limits.rotor_speed_max_rad_s

    def unpack(z):
        return (z[0], z[1], z[2]) if tail is not None else (z[0], 0.0, z[1])

    def outputs(z):
        theta, elevator, omega = unpack(z)
        return evaluate_model(aircraft, _state(speed_m_s, theta, h), [0.0, 0.0, omega], elevator_rad=elevator)

    def residual(z):
        d = outputs(z).derivative
        out = [d[0] / g, d[1] / g]
        return np.array(out + [d[3] * chord / g] if balance is not None else out)

    # start: the wing alone carries the weight (C_L = W / q̄S), thrust from a mid speed
    wing = aircraft.wing
    q_bar = 0.5 * float(density_kg_m3(h)) * speed_m_s**2
    theta0 = float(np.clip(aircraft.mass_kg * g / (q_bar * wing.area_m2 * wing.lift_slope_per_rad) - wing.incidence_rad,
                           *THETA_RANGE_RAD))
    omega0 = 0.4 * omega_max
    if tail is not None:
        lim = tail.elevator_limit_rad
        z0, lower, upper = [theta0, 0.0, omega0], [THETA_RANGE_RAD[0], -lim, 1.0], [THETA_RANGE_RAD[1], lim, omega_max]
    else:
        z0, lower, upper = [theta0, omega0], [THETA_RANGE_RAD[0], 1.0], [THETA_RANGE_RAD[1], omega_max]
    fit = least_squares(residual, z0, bounds=(lower, upper), xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=400)
    theta, elevator, omega = unpack(fit.x)
    worst = float(np.max(np.abs(fit.fun)))
    if worst > RESIDUAL_TOL:
        at = []
        if tail is not None and abs(abs(elevator) - tail.elevator_limit_rad) < 1e-6:
            at.append(f"the elevator is at its limit of ±{tail.elevator_limit_rad:.3f} rad")
        if omega > omega_max - 1e-3:
            at.append(f"the cruise rotor is at its speed limit of {omega_max:.0f} rad/s")
        if theta <= THETA_RANGE_RAD[0] + 1e-6 or theta >= THETA_RANGE_RAD[1] - 1e-6:
            at.append(f"the pitch attitude is at ±{THETA_RANGE_RAD[1]} rad")
        if balance is None:
            at.append("the configuration has no tail to balance the moment")
        why = "; ".join(at) or "the equilibrium equations have no root here"
        raise TrimError(f"no trim at {speed_m_s:g} m/s with the lift rotors stopped: the best point leaves a "
                        f"residual of {worst:.2e} (of g) ({why})")
    out = outputs(fit.x)
    power = float(out.rotor_power_w[2])
    if power > aircraft.limits.cruise_power_max_w:
        raise TrimError(f"no trim at {speed_m_s:g} m/s: it needs {power / 1e3:.1f} kW of cruise power, above the "
                        f"limit of {aircraft.limits.cruise_power_max_w / 1e3:.1f} kW")
    thrust = out.rotor_thrust_n
    forces = RotorForces(thrust[0], thrust[1], thrust[2], *out.rotor_power_w)
    _, extras = state_derivative(aircraft, tuple(_state(speed_m_s, theta, h)), forces, elevator_rad=elevator)  # tail lift
    return Trim(float(speed_m_s), float(theta), float(elevator), float(omega), power, float(thrust[2]),
                float(out.lift_n), float(extras.get("tail_lift_n", 0.0)), worst,
                _pitch_stiffness(aircraft, speed_m_s, theta, elevator, omega, h))


def _pitch_stiffness(aircraft, speed, theta, elevator, omega, altitude, step_rad=1e-4):
    """∂M/∂α by central differences: the airspeed turned by ±step at fixed attitude."""
    moments = []
    for alpha in (theta + step_rad, theta - step_rad):
        state = np.array([speed * np.cos(alpha), speed * np.sin(alpha), theta, 0.0, 0.0, altitude])
        q_dot = evaluate_model(aircraft, state, [0.0, 0.0, omega], elevator_rad=elevator).derivative[3]
        moments.append(q_dot * aircraft.pitch_inertia_kg_m2)
    return float((moments[0] - moments[1]) / (2 * step_rad))
