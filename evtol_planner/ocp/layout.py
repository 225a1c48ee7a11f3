"""The NLP's decision vector z, by name.

    z = [ controls      c / σ_Ω      3 × N   spline control points, knot by knot (front, rear, cruise)
          duration      T / σ_T      1       transition time
          states        X / σ_x      6 × Mx  states at the transcription's state points (0 for the march)
          rotor_speeds  Ω / σ_Ω      3 × M   rotor speeds at every model evaluation point ]

Every block is scaled to O(1) (σ below). Ω at every evaluation point is its own variable tied to
the splines by linear constraints Ω = S c: the nonlinear model then reads only per-point
variables and T, so the Hessian of the Lagrangian is block-diagonal plus one row for T.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

STATE_SCALE = np.array([50.0, 5.0, 0.1, 0.1, 500.0, 100.0])   # u, w, θ, q, x, h
SPEED_SCALE_RAD_S = 100.0
TIME_SCALE_S = 10.0
BLOCKS = ("controls", "duration", "states", "rotor_speeds")


@dataclass(frozen=True)
class Layout:
    control_points: int   # N
    points: int           # M, model evaluation points
    state_points: int     # Mx, points with state variables: M (collocation) or 0 (the march)

    @property
    def sizes(self) -> dict:
        return {"controls": 3 * self.control_points, "duration": 1, "states": 6 * self.state_points,
                "rotor_speeds": 3 * self.points}

    @property
    def slices(self) -> dict:
        out, start = {}, 0
        for name in BLOCKS:
            out[name] = slice(start, start + self.sizes[name])
            start += self.sizes[name]
        return out

    @property
    def size(self) -> int:
        return sum(self.sizes.values())

    @property
    def scales(self) -> np.ndarray:
        """σ of every entry of z: z = physical value / σ."""
        return np.concatenate([np.full(3 * self.control_points, SPEED_SCALE_RAD_S), [TIME_SCALE_S],
                               np.tile(STATE_SCALE, self.state_points), np.full(3 * self.points, SPEED_SCALE_RAD_S)])

    def split(self, z) -> dict:
        """Physical values of z's blocks: controls (3 × N, rad/s), duration (s), states (6 × Mx)
        or None, rotor_speeds (3 × M, rad/s). z may be numeric (numpy) or symbolic (CasADi)."""
        s = self.slices
        numeric = isinstance(z, np.ndarray)

        def block(name, rows):
            return z[s[name]].reshape(-1, rows).T if numeric else ca.reshape(z[s[name]], rows, -1)

        state_scale = STATE_SCALE[:, None] if numeric else ca.DM(STATE_SCALE)
        return {"controls": block("controls", 3) * SPEED_SCALE_RAD_S,
                "duration": z[s["duration"].start] * TIME_SCALE_S,
                "states": block("states", 6) * state_scale if self.state_points else None,
                "rotor_speeds": block("rotor_speeds", 3) * SPEED_SCALE_RAD_S}

    def pack(self, controls, duration, rotor_speeds, states=None) -> np.ndarray:
        """z from physical values (the shapes ``split`` returns)."""
        parts = [np.ravel(np.asarray(controls), order="F") / SPEED_SCALE_RAD_S, [duration / TIME_SCALE_S]]
        if self.state_points:
            parts.append(np.ravel(np.asarray(states) / STATE_SCALE[:, None], order="F"))
        parts.append(np.ravel(np.asarray(rotor_speeds), order="F") / SPEED_SCALE_RAD_S)
        return np.concatenate(parts)

    def index(self, block: str, row, point):
        """Position in z of entry ``row`` of ``block`` at ``point`` (a knot for controls)."""
        rows = {"controls": 3, "states": 6, "rotor_speeds": 3}[block]
        return self.slices[block].start + rows * np.asarray(point) + np.asarray(row)

    def point_index(self) -> np.ndarray:
        """(10 × M) positions in z of each point's w_k = [X_k (6), Ω_k (3), T] (collocation)."""
        k = np.arange(self.points)
        return np.concatenate([self.index("states", np.arange(6)[:, None], k[None, :]),
                               self.index("rotor_speeds", np.arange(3)[:, None], k[None, :]),
                               np.full((1, self.points), self.slices["duration"].start)])
