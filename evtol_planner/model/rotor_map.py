"""Rotor maps: the BEM rotor of ``bem.py`` reduced, exactly, to two functions of one angle.

In this model a rotor sees only its axial inflow V_x and its speed Ω (no edgewise flow), and
the polar does not depend on Reynolds or Mach number. Eq 14 is then homogeneous in
(V_x, V_θ = Ω_a r) (Ω_a: ``bem.aerodynamic_speed_rad_s``): every station's inflow angle φ depends
on the ratio V_x/(Ω_a R) alone, and the loads of Table 2 scale with ρ and the square of the
speeds. With the advance angle and reference speed

    ψ = atan2(V_x, Ω_a R),        s² = V_x² + (Ω_a R)²,

    T = ρ s² πR² c_T(ψ),          Q = ρ s² πR³ c_Q(ψ),          P = QΩ,

for the canonical inflow solution of ``bem.rotor_loads`` (the ψ-form of the propeller's
C_T(J), C_P(J), bounded for a stopped rotor where J is not). One rotor geometry is thus two
curves on ψ ∈ (−π/2, π/2); the optimizer evaluates them instead of solving eq 14 at every
station (``ocp/problem.py``, rotor model "map"), the simulator keeps the full BEM.

The curves are tabulated from ``bem.rotor_loads`` itself on a fine grid and fitted by a
least-squares cubic spline (C², as the optimizer needs). Where the canonical root jumps (a
stalled inboard station's lower root ends in a fold, at low advance ratio) c_T and c_Q have
steps; the fit smooths them over about one knot spacing (tests/test_rotor_map.py states what
that costs against the BEM; re-simulation through the full BEM measures what it costs a plan).
Power limits are imposed on an upper curve c_Q⁺ ≥ c_Q (the fit plus the envelope of where
the table lies above it), so a plan at its power limit holds it on the top of a step too.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field

import numpy as np

from ..io import atomic_path, cache_dir
from .backend import NUMPY
from .bem import Rotor, aerodynamic_speed_rad_s, rotor_loads

PSI_LIMIT_RAD = 1.55          # tabulated range |ψ| ≤ 1.55: |V_x| ≤ 48 Ω_a R (Ω_a ≥ 1 rad/s)
TABLE_STEP_RAD = 0.0025       # BEM samples
KNOT_STEP_RAD = 0.01          # least-squares spline knots
ENVELOPE_HALFWIDTH_RAD = 0.02  # c_Q⁺: window of the running maximum of the table above the fit
MAP_VERSION = 1               # part of the cache key: bump when the table's construction changes


def advance_angle_rad(omega_rad_s, axial_speed_m_s, radius_m, ops=NUMPY):
    """ψ = atan2(V_x, Ω_a R): 0 in hover, → ±π/2 as the rotor stops in an axial stream."""
    return ops.arctan2(axial_speed_m_s, aerodynamic_speed_rad_s(omega_rad_s, ops) * radius_m)


def reference_speed_squared_m2_s2(omega_rad_s, axial_speed_m_s, radius_m, ops=NUMPY):
    """s² = V_x² + (Ω_a R)², the speed the loads scale with."""
    return axial_speed_m_s**2 + (aerodynamic_speed_rad_s(omega_rad_s, ops) * radius_m) ** 2


def thrust_from_coefficient_n(c_thrust, density_kg_m3, speed_squared, radius_m):
    """T = ρ s² πR² c_T."""
    return density_kg_m3 * speed_squared * np.pi * radius_m**2 * c_thrust


def torque_from_coefficient_nm(c_torque, density_kg_m3, speed_squared, radius_m):
    """Q = ρ s² πR³ c_Q."""
    return density_kg_m3 * speed_squared * np.pi * radius_m**3 * c_torque


def tabulate_coefficients(rotor: Rotor, radius_m: float, psi_rad: np.ndarray):
    """(c_T, c_Q) at advance angles ψ from the numeric BEM (``bem.rotor_loads``), at a
    reference speed where Ω ≥ the speed floor, so Ω_a = Ω and the scaling is exact."""
    psi = np.asarray(psi_rad, dtype=float)
    speed = np.maximum(100.0, 4.0 * radius_m / np.cos(psi))     # Ω = s cos ψ / R ≥ 4 rad/s
    omega = speed * np.cos(psi) / radius_m
    loads = rotor_loads(rotor, omega, speed * np.sin(psi), 1.0, radius_m=radius_m)
    # the inverses of T = ρ s² πR² c_T and Q = ρ s² πR³ c_Q at ρ = 1
    return (loads.thrust_n / thrust_from_coefficient_n(1.0, 1.0, speed**2, radius_m),
            loads.torque_nm / torque_from_coefficient_nm(1.0, 1.0, speed**2, radius_m))


@dataclass(frozen=True, eq=False)
class RotorMap:
    """c_T(ψ), c_Q(ψ) of one rotor at tip radius ``radius_m``: the table, its C² fit, and
    the upper torque curve c_Q⁺ for power limits."""

    radius_m: float
    psi_rad: np.ndarray            # table grid
    thrust_coefficient: np.ndarray
    torque_coefficient: np.ndarray
    _splines: tuple = field(init=False, repr=False)
    _pieces: tuple = field(init=False, repr=False)

    def __post_init__(self):
        from scipy.interpolate import PPoly, make_lsq_spline
        from scipy.ndimage import maximum_filter1d

        psi = self.psi_rad
        inner = np.arange(psi[0] + KNOT_STEP_RAD, psi[-1] - 0.5 * KNOT_STEP_RAD, KNOT_STEP_RAD)
        knots = np.concatenate([[psi[0]] * 4, inner, [psi[-1]] * 4])

        thrust, torque = (make_lsq_spline(psi, values, knots, k=3)
                          for values in (self.thrust_coefficient, self.torque_coefficient))
        # c_Q⁺ = fit + the running maximum (over ±ENVELOPE_HALFWIDTH_RAD) of the table's excess
        # over the fit: ≈ the fit on smooth stretches (excess ~1e-6), the top of each step
        # where c_Q steps (excess up to half the step). Refitting that rings a little at the
        # plateaus' edges, so what is still below the table is added again (after 5 rounds
        # it is nowhere below the table by more than 1e-6 of the largest |c_Q|)
        window = 2 * int(round(ENVELOPE_HALFWIDTH_RAD / (psi[1] - psi[0]))) + 1
        target, upper = torque(psi), torque
        for _ in range(5):
            shortfall = np.maximum(self.torque_coefficient - upper(psi), 0.0)
            target = target + maximum_filter1d(shortfall, window, mode="nearest")
            upper = make_lsq_spline(psi, target, knots, k=3)
        object.__setattr__(self, "_splines", (thrust, torque, upper))
        # the three splines share their knots: as piecewise cubics on the same breakpoints,
        # c[j, i, s] the coefficient of (ψ − x_i)^(3−j) of spline s on piece i
        pieces = [PPoly.from_spline(sp) for sp in (thrust, torque, upper)]
        object.__setattr__(self, "_pieces", (pieces[0].x, np.stack([pp.c for pp in pieces], axis=-1)))

    def _clamped(self, psi_rad):
        return np.clip(psi_rad, self.psi_rad[0], self.psi_rad[-1])

    def coefficients(self, psi_rad):
        """(c_T, c_Q) of the fit at ψ (clamped to the table)."""
        value = self._values(self._clamped(np.asarray(psi_rad, dtype=float)))
        return value[..., 0], value[..., 1]

    def _pieces_at(self, clamped):
        """(coefficients (4, ..., 3) of the pieces holding ψ, ψ − their start (..., 1))."""
        x, c = self._pieces
        i = np.clip(np.searchsorted(x, clamped, side="right") - 1, 0, c.shape[1] - 1)
        return c[:, i], (clamped - x[i])[..., None]

    def _values(self, clamped):
        """The three splines at ψ (..., 3), by Horner on their shared pieces."""
        c, d = self._pieces_at(clamped)
        return ((c[0] * d + c[1]) * d + c[2]) * d + c[3]

    def casadi_function(self):
        """ψ → (c_T, c_Q, c_Q⁺) as a CasADi function of the same splines (casadi.bspline on
        their knots and coefficients, ψ clamped to the table), never inlined, so a symbolic
        graph can call it and differentiate through it to second order (the paper's march)."""
        cached = getattr(self, "_casadi_function", None)
        if cached is None:
            import casadi as ca

            psi = ca.MX.sym("psi")
            clamped = ca.fmin(ca.fmax(psi, float(self.psi_rad[0])), float(self.psi_rad[-1]))
            outs = [ca.bspline(clamped, ca.DM(s.c).T, [list(s.t)], [s.k], 1, {}) for s in self._splines]
            cached = ca.Function("rotor_map", [psi], outs, ["psi"], ["c_thrust", "c_torque", "c_torque_upper"],
                                 {"never_inline": True})
            object.__setattr__(self, "_casadi_function", cached)
        return cached

    def taylor_function(self):
        """ψ → (c_T, c_T', c_T'', c_Q, c_Q', c_Q'', c_Q⁺, c_Q⁺', c_Q⁺''): the three splines and
        their first two derivatives (as splines of their own: casadi.bspline values, nothing
        to differentiate), ψ clamped to the table, slope and curvature 0 outside it where the
        value is held. The optimizer's point data (model.symbolic.map_data_function)."""
        cached = getattr(self, "_taylor_function", None)
        if cached is None:
            import casadi as ca

            psi = ca.MX.sym("psi")
            lo, hi = float(self.psi_rad[0]), float(self.psi_rad[-1])
            clamped = ca.fmin(ca.fmax(psi, lo), hi)
            inside = (psi >= lo) * (psi <= hi)
            outs = []
            for s in self._splines:
                for nu in range(3):
                    d = s.derivative(nu) if nu else s
                    value = ca.bspline(clamped, ca.DM(d.c[:len(d.t) - d.k - 1]).T, [list(d.t)], [d.k], 1, {})
                    outs.append(value if nu == 0 else value * inside)
            cached = ca.Function("rotor_map_taylor", [psi], outs, {"never_inline": True})
            object.__setattr__(self, "_taylor_function", cached)
        return cached

    def upper_torque_coefficient(self, psi_rad):
        """c_Q⁺ at ψ (clamped to the table): the torque coefficient power limits are imposed on."""
        return self._values(self._clamped(np.asarray(psi_rad, dtype=float)))[..., 2]

    def loads(self, omega_rad_s, axial_speed_m_s, density_kg_m3):
        """(T, Q, P) from the fit, numeric."""
        psi = advance_angle_rad(omega_rad_s, axial_speed_m_s, self.radius_m)
        s2 = reference_speed_squared_m2_s2(omega_rad_s, axial_speed_m_s, self.radius_m)
        c_t, c_q = self.coefficients(psi)
        torque = torque_from_coefficient_nm(c_q, density_kg_m3, s2, self.radius_m)
        return (thrust_from_coefficient_n(c_t, density_kg_m3, s2, self.radius_m), torque,
                torque * np.asarray(omega_rad_s, dtype=float))


def _cache_key(rotor: Rotor, radius_m: float) -> str:
    """A digest of everything the map depends on: geometry, loss models, and the polar
    sampled densely (so any change of the airfoil table changes the key)."""
    alpha = np.linspace(-np.pi, np.pi, 1441)
    cl, cd = rotor.airfoil.coefficients(alpha, NUMPY)
    parts = [np.asarray(v, dtype=float).tobytes() for v in
             (rotor.r_m, rotor.chord_m, rotor.twist_rad, cl, cd,
              [rotor.blades, rotor.radius_m, rotor.hub_radius_m, radius_m, PSI_LIMIT_RAD, TABLE_STEP_RAD,
               KNOT_STEP_RAD, MAP_VERSION])]
    parts.append(f"{rotor.tip_loss}{rotor.hub_loss}{rotor.integration}".encode())
    return hashlib.sha256(b"".join(parts)).hexdigest()[:20]


_MAPS: dict = {}


def cached_table(path, names, build) -> tuple:
    """The arrays ``names`` from the .npz at ``path`` (the on-disk cache), else ``build()``'s,
    written there atomically (a read-only cache only costs the rebuild next time; an
    unreadable file is rebuilt; EVTOL_NO_MAP_CACHE=1 skips the read)."""
    if path.exists() and os.environ.get("EVTOL_NO_MAP_CACHE") != "1":
        try:
            with np.load(path) as data:
                return tuple(data[n] for n in names)
        except (OSError, ValueError, KeyError):
            pass
    table = build()
    try:
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez(tmp, **dict(zip(names, table)))
    except OSError:
        pass
    return table


def rotor_map(rotor: Rotor, radius_m: float | None = None) -> RotorMap:
    """The map of ``rotor`` at tip radius ``radius_m`` (default its own): from memory, else
    from the on-disk cache (``io.cache_dir``), else tabulated now (~0.5 s) and cached
    (written atomically)."""
    radius = float(rotor.radius_m if radius_m is None else radius_m)
    key = _cache_key(rotor, radius)
    if key in _MAPS:
        return _MAPS[key]

    def build():
        psi = np.linspace(-PSI_LIMIT_RAD, PSI_LIMIT_RAD, int(round(2 * PSI_LIMIT_RAD / TABLE_STEP_RAD)) + 1)
        return (psi, *tabulate_coefficients(rotor, radius, psi))
    table = cached_table(cache_dir() / f"rotor_map_{key}.npz", ("psi", "c_thrust", "c_torque"), build)
    result = RotorMap(radius, *table)
    _MAPS[key] = result
    return result
