"""The transition's constraints (paper eqs 22–23, Table 3), each declared once with its bounds.

    0 ≤ P⁺_lift ≤ P_lift,max per rotor,  0 ≤ P⁺_cruise ≤ P_cruise,max   (on the upper power of
                                                                      the rotor map, ≥ P)
    0 ≤ Ω ≤ Ω_max,  |θ| ≤ θ_max,  |h − h_0| ≤ Δh                       (path)
    |δ_e| ≤ δ_max,  |dδ_e/dt| ≤ δ̇_max,  q̇_f = 0                         (with a tail: transcriptions)
    x(0) = hover trim,  h_f = h_0,  q_f = 0,  ẋ_f ≥ V_f,  Ω_lift,f = 0    (ends)

The altitude band is the paper code's: without it the optimum dives and climbs back, trading
height for energy, which is not a constant-altitude transition. P_lift,f = QΩ = 0 is imposed as
Ω_lift,f = 0: the same optima, without the degenerate gradient ∂(QΩ)/∂Ω = Q(Ω=0) ≈ 0 that makes
multipliers blow up. The constraints on states are bounds on z where the transcription has
state variables, and rows of g where it has not (the march).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.pitch import elevator_limit_rad
from ..request import initial_state
from .layout import Layout

DURATION_BOUNDS_S = (2.0, 60.0)
CONTROL_MIN_RAD_S = -100.0
ELEVATOR_KNOT_FACTOR = 2.0     # elevator control points within ±2 δ_max; the elevator at the points within ±δ_max


@dataclass(frozen=True)
class Block:
    """Rows of g with their bounds: numbers, arrays, or functions of the request."""

    name: str
    rows: int
    lower: object
    upper: object


class Constraints:
    """g as a list of named blocks."""

    def __init__(self):
        self.blocks: list[Block] = []
        self.expressions = []

    def add(self, name: str, rows: int, lower, upper, expression=None) -> int:
        """Declares a block; returns its first row."""
        start = self.size
        self.blocks.append(Block(name, int(rows), lower, upper))
        if expression is not None:
            self.expressions.append(expression)
        return start

    @property
    def size(self) -> int:
        return sum(b.rows for b in self.blocks)

    @property
    def slices(self) -> dict:
        out, start = {}, 0
        for b in self.blocks:
            out[b.name] = slice(start, start + b.rows)
            start += b.rows
        return out

    def bounds(self, request):
        """(lbg, ubg) for ``request``."""
        def value(bound):
            return bound(request) if callable(bound) else bound
        lbg, ubg = np.empty(self.size), np.empty(self.size)
        for b, s in zip(self.blocks, self.slices.values()):
            lbg[s], ubg[s] = value(b.lower), value(b.upper)
        return lbg, ubg


# bounds of the path and end constraints on states, shared by every transcription
def pitch_bounds_rad(aircraft):
    return -aircraft.limits.pitch_max_rad, aircraft.limits.pitch_max_rad


def altitude_band_m(aircraft, request, fractions=None):
    """(lower, upper) of h: the band about the target altitude; from a start outside it, a
    funnel from the start's offset that narrows linearly to the band at the end (τ = 1), so
    the band is approached, not imposed."""
    band = aircraft.mission.altitude_band_m
    excess = max(0.0, abs(request.initial_altitude_offset_m) - band)
    width = band if fractions is None else band + excess * (1.0 - np.asarray(fractions))
    return request.altitude_m - width, request.altitude_m + width


def pitch_limits_rad(aircraft, request, fractions):
    """±θ_max, widened to a funnel like the altitude band's when the start is outside it."""
    lim = aircraft.limits.pitch_max_rad
    width = lim + max(0.0, abs(request.initial_theta_rad) - lim) * (1.0 - np.asarray(fractions))
    return -width, width


def final_speed_bounds_m_s(request):
    return request.final_speed_m_s, np.inf


def variable_bounds(layout: Layout, aircraft, request, fractions=None):
    """(lbz, ubz), scaled like z: controls and rotor speeds, T within DURATION_BOUNDS_S, and
    the state bounds where z has states (``fractions``: the state points' τ)."""
    lim = aircraft.limits
    lo, hi = np.full(layout.size, -np.inf), np.full(layout.size, np.inf)
    s = layout.slices
    lo[s["controls"]], hi[s["controls"]] = CONTROL_MIN_RAD_S, lim.rotor_speed_max_rad_s
    lo[s["duration"]], hi[s["duration"]] = DURATION_BOUNDS_S
    lo[s["rotor_speeds"]], hi[s["rotor_speeds"]] = 0.0, lim.rotor_speed_max_rad_s
    if layout.elevator:                                                          # |δ| ≤ δ_max at the points
        limit = elevator_limit_rad(aircraft)
        lo[s["elevator"]], hi[s["elevator"]] = -limit, limit
        lo[s["elevator_controls"]], hi[s["elevator_controls"]] = -ELEVATOR_KNOT_FACTOR * limit, ELEVATOR_KNOT_FACTOR * limit
        if request.initial_elevator_rad is not None:                             # a re-plan: no jump
            lo[layout.index("elevator", 0, 0)] = hi[layout.index("elevator", 0, 0)] = request.initial_elevator_rad
    last = layout.points - 1
    hi[layout.index("rotor_speeds", np.arange(2), last)] = 0.0                   # Ω_lift,f = 0
    if layout.state_points:
        k, final = np.arange(layout.state_points), layout.state_points - 1
        theta, h = layout.index("states", 2, k), layout.index("states", 5, k)
        tau = np.linspace(0.0, 1.0, layout.state_points) if fractions is None else fractions
        lo[theta], hi[theta] = pitch_limits_rad(aircraft, request, tau)
        lo[h], hi[h] = altitude_band_m(aircraft, request, tau)
        first = layout.index("states", np.arange(6), 0)
        lo[first] = hi[first] = initial_state(request, aircraft)          # hover trim, or the given state
        lo[layout.index("states", 5, final)] = hi[layout.index("states", 5, final)] = request.altitude_m   # h_f = h_0
        lo[layout.index("states", 3, final)] = hi[layout.index("states", 3, final)] = 0.0                  # q_f = 0
    scales = layout.scales
    return lo / scales, hi / scales
