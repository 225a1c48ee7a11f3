"""The NLP's decision vector z, by name.

    z = [ controls           c / σ_Ω      3 × N   spline control points, knot by knot (front, rear, cruise)
          elevator_controls  c_δ / σ_δ    N       the elevator's control points (an aircraft with a tail)
          duration           T / σ_T      1       transition time
          states             X / σ_x      6 × Mx  states at the transcription's state points (0 for the march)
          rotor_speeds       Ω / σ_Ω      3 × M   rotor speeds at every model evaluation point
          elevator           δ / σ_δ      M       the elevator at every model evaluation point (with a tail) ]

Every block is scaled to O(1) (σ below). Ω and δ at every evaluation point are variables of
their own tied to the splines by linear constraints Ω = S c, δ = S c_δ: the nonlinear model then
reads only per-point variables and T, so the Hessian of the Lagrangian is block-diagonal plus
one row for T. Without a tail the two elevator blocks are empty.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

STATE_SCALE = np.array([50.0, 5.0, 0.1, 0.1, 500.0, 100.0])   # u, w, θ, q, x, h
SPEED_SCALE_RAD_S = 100.0
ELEVATOR_SCALE_RAD = 0.5
TIME_SCALE_S = 10.0
BLOCKS = ("controls", "elevator_controls", "duration", "states", "rotor_speeds", "elevator")
ROWS = {"controls": 3, "elevator_controls": 1, "states": 6, "rotor_speeds": 3, "elevator": 1}


@dataclass(frozen=True)
class Layout:
    control_points: int   # N
    points: int           # M, model evaluation points
    state_points: int     # Mx, points with state variables: M (collocation) or 0 (the march)
    elevator: bool = False  # whether z carries the elevator (an aircraft with a tail)

    @property
    def sizes(self) -> dict:
        e = int(self.elevator)
        return {"controls": 3 * self.control_points, "elevator_controls": e * self.control_points, "duration": 1,
                "states": 6 * self.state_points, "rotor_speeds": 3 * self.points, "elevator": e * self.points}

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
        sizes = self.sizes
        return np.concatenate([np.full(sizes["controls"], SPEED_SCALE_RAD_S),
                               np.full(sizes["elevator_controls"], ELEVATOR_SCALE_RAD), [TIME_SCALE_S],
                               np.tile(STATE_SCALE, self.state_points), np.full(sizes["rotor_speeds"], SPEED_SCALE_RAD_S),
                               np.full(sizes["elevator"], ELEVATOR_SCALE_RAD)])

    def split(self, z) -> dict:
        """Physical values of z's blocks: controls (3 × N, rad/s), duration (s), states (6 × Mx)
        or None, rotor_speeds (3 × M, rad/s), elevator_controls (N, rad) and elevator (M, rad)
        or None without a tail. z may be numeric (numpy) or symbolic (CasADi)."""
        s = self.slices
        numeric = isinstance(z, np.ndarray)

        def block(name, rows):
            return z[s[name]].reshape(-1, rows).T if numeric else ca.reshape(z[s[name]], rows, -1)

        state_scale = STATE_SCALE[:, None] if numeric else ca.DM(STATE_SCALE)
        out = {"controls": block("controls", 3) * SPEED_SCALE_RAD_S,
               "duration": z[s["duration"].start] * TIME_SCALE_S,
               "states": block("states", 6) * state_scale if self.state_points else None,
               "rotor_speeds": block("rotor_speeds", 3) * SPEED_SCALE_RAD_S,
               "elevator_controls": None, "elevator": None}
        if self.elevator:
            out["elevator_controls"] = z[s["elevator_controls"]] * ELEVATOR_SCALE_RAD
            out["elevator"] = z[s["elevator"]] * ELEVATOR_SCALE_RAD
        return out

    def pack(self, controls, duration, rotor_speeds, states=None, elevator_controls=None, elevator=None) -> np.ndarray:
        """z from physical values (the shapes ``split`` returns; the elevator 0 if not given)."""
        parts = [np.ravel(np.asarray(controls), order="F") / SPEED_SCALE_RAD_S]
        if self.elevator:
            parts.append(np.zeros(self.control_points) if elevator_controls is None
                         else np.ravel(elevator_controls) / ELEVATOR_SCALE_RAD)
        parts.append([duration / TIME_SCALE_S])
        if self.state_points:
            parts.append(np.ravel(np.asarray(states) / STATE_SCALE[:, None], order="F"))
        parts.append(np.ravel(np.asarray(rotor_speeds), order="F") / SPEED_SCALE_RAD_S)
        if self.elevator:
            parts.append(np.zeros(self.points) if elevator is None else np.ravel(elevator) / ELEVATOR_SCALE_RAD)
        return np.concatenate(parts)

    def index(self, block: str, row, point):
        """Position in z of entry ``row`` of ``block`` at ``point`` (a knot for the controls)."""
        return self.slices[block].start + ROWS[block] * np.asarray(point) + np.asarray(row)

    def point_index(self) -> np.ndarray:
        """(10 × M, 11 × M with the elevator) positions in z of each point's w_k = [X_k (6),
        Ω_k (3), δ_k (with a tail), T] (collocation)."""
        k = np.arange(self.points)
        rows = [self.index("states", np.arange(6)[:, None], k[None, :]),
                self.index("rotor_speeds", np.arange(3)[:, None], k[None, :])]
        if self.elevator:
            rows.append(self.index("elevator", 0, k)[None, :])
        rows.append(np.full((1, self.points), self.slices["duration"].start))
        return np.concatenate(rows)
