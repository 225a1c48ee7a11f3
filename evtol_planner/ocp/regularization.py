"""A small regularization of the objective, which makes the optimum unique.

The energy is nearly flat in two directions. Once a lift rotor has handed the weight over to
the wing it draws almost no power at any low speed (P ∝ Ω³), so E hardly depends on its speed
profile; and E hardly depends on the transition time T (two optima a few parts in 10⁶ apart in
E can have T 0.4 s and rotor-speed profiles several percent apart). The objective therefore adds

    R = w_Ω Σ_groups ∫₀¹ (d²Ω/dτ²)² dτ  +  w_δ ∫₀¹ (d²δ_e/dτ²)² dτ  +  w_T T²
                                                     (τ = t/T, Ω in rad/s, δ_e in rad, T in s)

the splines' bending energy (exact for natural cubic splines: splines.curvature_gram_matrix),
which among controls of nearly equal energy picks the smoothest, and a pull towards the
shorter transition; with a tail, the elevator's bending energy likewise. The weights are small
enough that E moves by less than 0.01 % on the nominal plans (docs/model.md); plans report R
beside E, and E never includes it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .layout import ELEVATOR_SCALE_RAD, SPEED_SCALE_RAD_S, TIME_SCALE_S, Layout
from .splines import curvature_gram_matrix

ENERGY_SCALE_J = 1e7           # the NLP's objective is (E + R) / ENERGY_SCALE_J


@dataclass(frozen=True)
class Regularization:
    curvature_weight_j_per_rad2_s2: float = 1e-3    # w_Ω, J/(rad/s)²
    duration_weight_j_per_s2: float = 0.0           # w_T, J/s²
    elevator_curvature_weight_j_per_rad2: float = 1.0   # w_δ, J/rad²

    def __post_init__(self):
        for name in ("curvature_weight_j_per_rad2_s2", "duration_weight_j_per_s2",
                     "elevator_curvature_weight_j_per_rad2"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"field '{name}' = {value!r} is outside the allowed range [0, inf)")

    def hessian(self, layout: Layout) -> sp.csc_matrix:
        """H with ½ zᵀ H z = R / ENERGY_SCALE_J. The controls block of z is knot-major (entry
        3j + g is knot j of group g), so Σ_g c_gᵀ K c_g = c_zᵀ (K ⊗ I₃) c_z."""
        K = curvature_gram_matrix(layout.control_points)
        H = sp.lil_matrix((layout.size, layout.size))
        s, d = layout.slices["controls"], layout.slices["duration"].start
        H[s, s] = sp.kron(sp.csc_matrix(2.0 * self.curvature_weight_j_per_rad2_s2 * SPEED_SCALE_RAD_S**2 * K),
                          sp.identity(3))
        H[d, d] = 2.0 * self.duration_weight_j_per_s2 * TIME_SCALE_S**2
        if layout.elevator:
            e = layout.slices["elevator_controls"]
            H[e, e] = 2.0 * self.elevator_curvature_weight_j_per_rad2 * ELEVATOR_SCALE_RAD**2 * K
        return (H / ENERGY_SCALE_J).tocsc()

    def value_j(self, control_points_rad_s, duration_s: float, elevator_control_points_rad=None) -> float:
        """R of a plan: its control points (3 × N, rad/s), T and the elevator's control points (rad)."""
        K = curvature_gram_matrix(np.shape(control_points_rad_s)[1])
        bending = sum(c @ K @ c for c in np.asarray(control_points_rad_s))
        value = self.curvature_weight_j_per_rad2_s2 * bending + self.duration_weight_j_per_s2 * duration_s**2
        if elevator_control_points_rad is not None:
            c = np.asarray(elevator_control_points_rad, dtype=float)
            value += self.elevator_curvature_weight_j_per_rad2 * c @ K @ c
        return float(value)

    def to_dict(self) -> dict:
        return {"kind": "R = w_Ω Σ ∫₀¹ (d²Ω/dτ²)² dτ + w_δ ∫₀¹ (d²δ_e/dτ²)² dτ + w_T T²",
                "curvature_weight_j_per_rad2_s2": self.curvature_weight_j_per_rad2_s2,
                "duration_weight_j_per_s2": self.duration_weight_j_per_s2,
                "elevator_curvature_weight_j_per_rad2": self.elevator_curvature_weight_j_per_rad2}


DEFAULT_REGULARIZATION = Regularization()
NO_REGULARIZATION = Regularization(0.0, 0.0, 0.0)
