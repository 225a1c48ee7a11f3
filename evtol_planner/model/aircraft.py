"""The aircraft: mass properties, wing, rotor groups, limits; and the numeric evaluation of
the full model (BEM of all three rotors + eqs 1–6) used by the simulator and re-simulation."""
from __future__ import annotations

import math

from dataclasses import dataclass, replace

import numpy as np

from .atmosphere import density_kg_m3
from .bem import Rotor, rotor_loads
from .dynamics import RotorForces, rotor_axial_speeds_m_s, rotor_edgewise_speeds_m_s, state_derivative
from .edgewise import edgewise_rotor_loads
from .pitch import Balance
from .powertrain import Powertrain
from .wind import air_relative_velocity_m_s
from .wing import Wing


@dataclass(frozen=True)
class Limits:
    lift_power_max_w: float       # per lift rotor
    cruise_power_max_w: float
    pitch_max_rad: float
    rotor_speed_max_rad_s: float  # a generous mechanical bound for the optimizer and the sim


@dataclass(frozen=True)
class Mission:
    initial_speed_m_s: float
    altitude_m: float
    final_speed_m_s: float
    altitude_band_m: float = 0.3
    # the rotor-speed splines' control points a plan has by default (docs/model.md "Control
    # refinement": what larger N gain in E and cost in re-simulation fidelity)
    control_points: int = 8


@dataclass(frozen=True)
class Aircraft:
    name: str
    mass_kg: float
    pitch_inertia_kg_m2: float
    gravity_m_s2: float
    wing: Wing
    lift_rotor: Rotor
    cruise_rotor: Rotor
    lift_rotors_per_group: int
    front_arm_m: float
    rear_arm_m: float
    limits: Limits
    mission: Mission
    source: str = ""
    balance: Balance | None = None     # where wing, tail and cruise rotor act (pitch.py); None: M_a = 0
    powertrain: Powertrain | None = None   # motors, inverters, battery (powertrain.py); None: shaft energy
    rotor_flow: str = "axial"              # "edgewise": rotors also see in-plane flow (edgewise.py)

    def with_changes(self, mass_kg=None, lift_rotor_diameter_m=None, cruise_rotor_diameter_m=None):
        """A copy with another mass or rotor diameters (0/None keeps the configured value)."""
        out = self
        if mass_kg:
            out = replace(out, mass_kg=float(mass_kg))
        if lift_rotor_diameter_m:
            out = replace(out, lift_rotor=out.lift_rotor.with_radius(0.5 * lift_rotor_diameter_m))
        if cruise_rotor_diameter_m:
            out = replace(out, cruise_rotor=out.cruise_rotor.with_radius(0.5 * cruise_rotor_diameter_m))
        return out

    def initial_state(self, altitude_m=None):
        h = self.mission.altitude_m if altitude_m is None else altitude_m
        return np.array([self.mission.initial_speed_m_s, 0.0, 0.0, 0.0, 0.0, h])

    def disk_loading_n_m2(self, rotor: Rotor):
        """m g / (π r²), as in the paper's Fig 6."""
        return self.mass_kg * self.gravity_m_s2 / (np.pi * rotor.radius_m**2)


@dataclass(frozen=True)
class ModelOutputs:
    derivative: np.ndarray       # (6,) or (..., 6)
    power_w: np.ndarray          # total shaft power of all rotors (eq 24)
    rotor_power_w: np.ndarray    # (..., 3) one rotor of each group
    rotor_thrust_n: np.ndarray   # (..., 3)
    rotor_torque_nm: np.ndarray  # (..., 3)
    alpha_rad: np.ndarray
    lift_n: np.ndarray
    phi_rad: tuple = None        # (lift pair, cruise) warm starts: station inflow angles (axial flow), (v, u_θ) (edgewise)
    electrical_power_w: np.ndarray = None   # taken from the battery (powertrain.py); = power_w without one
    rotor_h_force_n: np.ndarray = None      # (..., 3) in-plane H-forces (edgewise flow), else None
    converged: np.ndarray = None            # edgewise flow: every annulus's balances met (edgewise.py), else None


def evaluate_model(aircraft: Aircraft, state, rotor_speeds_rad_s, phi_guess=None, environment=None,
                   elevator_rad=0.0) -> ModelOutputs:
    """Numeric model: bracketed BEM for the three rotors then eqs 1–6.
    ``state`` (..., 6), ``rotor_speeds_rad_s`` (..., 3) ordered front, rear, cruise;
    ``environment`` (environment.Environment): wind and model mismatch, None for the nominal
    aircraft in still air; ``elevator_rad``: the tail's elevator (an aircraft with a tail)."""
    state = np.asarray(state, dtype=float)
    speeds = np.asarray(rotor_speeds_rad_s, dtype=float)
    u, w, theta, h = state[..., 0], state[..., 1], state[..., 2], state[..., 5]
    env = environment
    air = None if env is None else air_relative_velocity_m_s(u, w, theta, env.wind_x_m_s, env.wind_h_m_s)
    rho = density_kg_m3(h)
    body = (u, w) if air is None else air
    vx_front, vx_rear, vx_cruise = rotor_axial_speeds_m_s(*body)
    lift_speeds = np.stack([speeds[..., 0], speeds[..., 1]], -1)
    lift_rho = rho[..., None] if np.ndim(rho) else rho
    edgewise = aircraft.rotor_flow == "edgewise"
    # Both lift groups share one geometry: solve them together (one vectorized search).
    if edgewise:
        ve_front, ve_rear, ve_cruise = rotor_edgewise_speeds_m_s(*body)
        lift = edgewise_rotor_loads(aircraft.lift_rotor, lift_speeds, np.stack([vx_front, vx_rear], -1),
                                    np.stack([ve_front, ve_rear], -1), lift_rho,
                                    start=None if phi_guess is None else phi_guess[0])
        cruise = edgewise_rotor_loads(aircraft.cruise_rotor, speeds[..., 2], vx_cruise, ve_cruise, rho,
                                      start=None if phi_guess is None else phi_guess[1])
        h = (lift.h_force_n[..., 0], lift.h_force_n[..., 1], cruise.h_force_n)
    else:
        lift = rotor_loads(aircraft.lift_rotor, lift_speeds, np.stack([vx_front, vx_rear], -1), lift_rho,
                           phi_guess=None if phi_guess is None else phi_guess[0])
        cruise = rotor_loads(aircraft.cruise_rotor, speeds[..., 2], vx_cruise, rho,
                             phi_guess=None if phi_guess is None else phi_guess[1])
        h = (0.0, 0.0, 0.0)
    kt, kp = ((1.0, 1.0, 1.0), (1.0, 1.0, 1.0)) if env is None else (env.thrust_factor, env.power_factor)
    forces = RotorForces(kt[0] * lift.thrust_n[..., 0], kt[1] * lift.thrust_n[..., 1], kt[2] * cruise.thrust_n,
                         kp[0] * lift.power_w[..., 0], kp[1] * lift.power_w[..., 1], kp[2] * cruise.power_w,
                         kt[0] * h[0], kt[1] * h[1], kt[2] * h[2])
    mass = None if env is None else aircraft.mass_kg * env.mass_factor
    derivative, extras = state_derivative(aircraft, tuple(state[..., i] for i in range(6)), forces, mass_kg=mass,
                                          air_velocity_m_s=air, elevator_rad=elevator_rad)
    return ModelOutputs(
        derivative=np.stack(derivative, -1),
        power_w=extras["power_w"], electrical_power_w=extras["electrical_power_w"],
        rotor_power_w=np.stack([forces.power_front_w, forces.power_rear_w, forces.power_cruise_w], -1),
        rotor_thrust_n=np.stack([forces.thrust_front_n, forces.thrust_rear_n, forces.thrust_cruise_n], -1),
        rotor_torque_nm=np.stack([kp[0] * lift.torque_nm[..., 0], kp[1] * lift.torque_nm[..., 1],
                                  kp[2] * cruise.torque_nm], -1),
        alpha_rad=extras["alpha_rad"], lift_n=extras["lift_n"],
        phi_rad=(lift.inflow, cruise.inflow) if edgewise else (lift.phi_rad, cruise.phi_rad),
        rotor_h_force_n=np.stack(np.broadcast_arrays(*[forces.h_force_front_n, forces.h_force_rear_n,
                                                      forces.h_force_cruise_n]), -1) if edgewise else None,
        converged=np.all(lift.converged, axis=-1) & cruise.converged if edgewise else None)


def hover_trim(aircraft: Aircraft, altitude_m=None):
    """Lift-rotor speed at which the 8 lift rotors carry the weight at zero speed. Returns
    (omega_rad_s, thrust_n, power_w) of one rotor.

    In still air the BEM inflow angles do not depend on Ω (eq 14 scales with V_θ = Ωr when
    V_x = 0), so thrust ∝ Ω² exactly above the speed floor: Ω = Ω_ref·√(T_needed/T_ref), then
    one correction step for rounding."""
    h = aircraft.mission.altitude_m if altitude_m is None else altitude_m
    rho = float(density_kg_m3(h))
    needed = aircraft.mass_kg * aircraft.gravity_m_s2 / (2 * aircraft.lift_rotors_per_group)
    omega = 100.0
    for _ in range(3):
        thrust = float(rotor_loads(aircraft.lift_rotor, omega, 0.0, rho).thrust_n)
        if not thrust > 0:
            raise ValueError(f"lift rotor of '{aircraft.name}' gives no thrust in hover at {omega:.1f} rad/s")
        omega = omega * math.sqrt(needed / thrust)
    loads = rotor_loads(aircraft.lift_rotor, omega, 0.0, rho)
    return omega, float(loads.thrust_n), float(loads.power_w)
