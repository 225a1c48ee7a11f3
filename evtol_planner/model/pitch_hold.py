"""The pitch stability augmentation of an aircraft that is unstable in pitch (the GUAM
lift+cruise with its CG behind the neutral point, docs/model.md): part of the vehicle, so the
simulator flies it at its physics rate on the plan's pitch that each setpoint carries
(evtol_planner/sim/simulator.py), and the plan's re-simulation flies it continuously (ocp/resimulate.py).

Flown open loop, such a plan diverges from any model difference however small: the rotor
maps agree with the BEM to about 1e-6, and the pitch error still grows e-fold in about a
second once the tail has dynamic pressure. A real aircraft flies with a stability
augmentation, and so does the re-simulation that checks the plan: the elevator adds

    δ_fb = (I_yy / M_δ) (ω² (θ_plan − θ) + 2 ζ ω (q_plan − q)),     M_δ = x_t q̄_t S_t a_t τ

to the plan's δ_e, within ±δ_max, above ``min_speed_m_s`` (V_h). M_δ is the elevator's
pitching moment per radian (the tail lift's τ a_t q̄_t S_t at the tail's lever arm x_t,
pitch.py; negative: trailing edge down pitches the nose down). Below V_h the feedback fades
in with the tail's dynamic pressure, δ_fb · V²/V_h²: near hover the tail has no authority,
the lift rotors' differential thrust (the plan's) holds pitch, and the instability the hold
is for grows with q̄ too. V_h = 25 m/s is about where the GUAM plan hands pitch control from
the rotors to the elevator. Above it the error dynamics are second order with ω and ζ
wherever the elevator is not saturated. How much δ_fb the flight needs measures how well the
plan holds pitch by itself (the re-simulation reports its largest value).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .atmosphere import density_kg_m3
from .pitch import tail_of


@dataclass(frozen=True)
class PitchHold:
    frequency_rad_s: float = 3.0      # ω of the pitch-error dynamics
    damping_ratio: float = 0.8        # ζ
    min_speed_m_s: float = 25.0       # V_h: full feedback from this airspeed, faded in below it

    def elevator_moment_nm_per_rad(self, aircraft, state) -> float:
        """M_δ = x_t · ½ρV² S_t a_t τ at the state's airspeed (at least ``min_speed_m_s``)."""
        tail = tail_of(aircraft)
        speed_sq = max(float(state[0]) ** 2 + float(state[1]) ** 2, self.min_speed_m_s**2)
        dynamic_pressure = 0.5 * float(density_kg_m3(state[5])) * speed_sq
        return (tail.position_m[0] * dynamic_pressure * tail.surface.area_m2 * tail.surface.lift_slope_per_rad
                * tail.elevator_effectiveness)

    def feedback_rad(self, aircraft, state, pitch_ref_rad: float, pitch_rate_ref_rad_s: float) -> float:
        """δ_fb (module docstring) on the pitch errors of ``state`` against the reference θ and q."""
        w, z = self.frequency_rad_s, self.damping_ratio
        wanted = w**2 * (pitch_ref_rad - state[2]) + 2 * z * w * (pitch_rate_ref_rad_s - state[3])     # rad/s²
        fade = min(1.0, (float(state[0]) ** 2 + float(state[1]) ** 2) / self.min_speed_m_s**2)
        return fade * aircraft.pitch_inertia_kg_m2 * wanted / self.elevator_moment_nm_per_rad(aircraft, state)

    def elevator_rad(self, aircraft, state, plan_state, plan_elevator_rad: float) -> float:
        """The plan's elevator plus δ_fb against ``plan_state``'s θ and q, within the tail's limit."""
        feedback = self.feedback_rad(aircraft, state, plan_state[2], plan_state[3])
        limit = tail_of(aircraft).elevator_limit_rad
        return float(np.clip(plan_elevator_rad + feedback, -limit, limit))
