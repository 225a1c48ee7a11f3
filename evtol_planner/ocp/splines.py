"""Natural cubic splines of the rotor-speed controls (paper section III.D).

N control points sit at uniform fractions τ_j = j/(N−1) of the transition time, so the spline
value at any fixed fraction τ is a fixed linear combination of the control points: the
transcription uses the constant matrix S(τ) with Ω(τ) = S c, whatever the transition time."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def knot_fractions(num_control_points: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, num_control_points)


def natural_spline_matrix(num_control_points: int, fractions, derivative: int = 0) -> np.ndarray:
    """S with S[k, j] = value (or its ``derivative``-th τ-derivative) at fractions[k] of the
    natural cubic spline through e_j."""
    knots = knot_fractions(num_control_points)
    spline = CubicSpline(knots, np.eye(num_control_points), bc_type="natural", axis=0)
    return spline(np.asarray(fractions, dtype=float), derivative)


def curvature_gram_matrix(num_control_points: int) -> np.ndarray:
    """K with cᵀ K c = ∫₀¹ (d²s/dτ²)² dτ for the natural cubic spline s through the control
    points c (its bending energy), exactly: s'' is linear between knots (zero at both ends),
    so with D[j, :] = s''(τ_j) per unit control point and the linear elements' mass matrix G
    (G_jj = 2h/3 inside, h/3 at the ends, G_j,j±1 = h/6, h = 1/(N−1)), K = Dᵀ G D."""
    n = num_control_points
    knots = knot_fractions(n)
    h = knots[1] - knots[0]
    second = CubicSpline(knots, np.eye(n), bc_type="natural", axis=0).derivative(2)(knots)   # D (N × N)
    mass = np.diag(np.full(n, 2 * h / 3)) + np.diag(np.full(n - 1, h / 6), 1) + np.diag(np.full(n - 1, h / 6), -1)
    mass[0, 0] = mass[-1, -1] = h / 3
    return second.T @ mass @ second


class ControlSchedule:
    """A plan's controls over time: ``schedule(t)`` → the three rotor-speed splines (…, 3)
    rad/s, held at the end values outside [0, T] and never negative (a spline may dip between
    knots); ``schedule.elevator_rad(t)`` → the elevator's spline (the same knots), within
    ±``elevator_limit_rad``, 0 without elevator control points."""

    def __init__(self, duration_s: float, control_points_rad_s, elevator_control_points_rad=None,
                 elevator_limit_rad: float = np.inf):
        self.duration_s = float(duration_s)
        self.control_points = np.asarray(control_points_rad_s, dtype=float)   # (3, N)
        self.knot_times_s = knot_fractions(self.control_points.shape[1]) * self.duration_s
        self._spline = CubicSpline(self.knot_times_s, self.control_points.T, bc_type="natural", axis=0)
        self._elevator = None
        self.elevator_limit_rad = float(elevator_limit_rad)
        if elevator_control_points_rad is not None:
            self._elevator = CubicSpline(self.knot_times_s, np.asarray(elevator_control_points_rad, dtype=float),
                                         bc_type="natural")

    def __call__(self, time_s):
        t = np.clip(np.asarray(time_s, dtype=float), 0.0, self.duration_s)
        return np.maximum(self._spline(t), 0.0)

    def elevator_rad(self, time_s):
        t = np.clip(np.asarray(time_s, dtype=float), 0.0, self.duration_s)
        if self._elevator is None:
            return np.zeros_like(t)
        return np.clip(self._elevator(t), -self.elevator_limit_rad, self.elevator_limit_rad)


class TabulatedSchedule:
    """A control history given as samples (time_s, 3 speeds): linear in between."""

    def __init__(self, time_s, speeds_rad_s):
        self.time_s = np.asarray(time_s, dtype=float)
        self.speeds = np.asarray(speeds_rad_s, dtype=float)
        self.duration_s = float(self.time_s[-1] - self.time_s[0])

    def __call__(self, time_s):
        t = np.asarray(time_s, dtype=float)
        return np.stack([np.interp(t, self.time_s, self.speeds[:, i]) for i in range(3)], -1)

    def elevator_rad(self, time_s):
        return np.zeros_like(np.asarray(time_s, dtype=float))
