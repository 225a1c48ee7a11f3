"""Airfoil section polars: lift and drag coefficients versus angle of attack.

Two kinds, both smooth so that the optimizer sees continuous derivatives:
- ``AnalyticPolar``: Cl = cl0 + cl_alpha·α, Cd = cd0 + cd1·α + cd2·α² (the paper's code:
  Cl = 2πα, Cd = 0.005 + 0.5α², no stall);
- ``TablePolar``: a table (α, Cl, Cd) interpolated by a C² cubic B-spline. The numeric back
  end evaluates it with scipy's BSpline, the CasADi back end with ``casadi.bspline`` built from
  the very same knots and coefficients, so both agree to rounding. The CasADi spline is wrapped
  in a never-inlined function so that SX expressions (the optimizer's node functions) can call
  it and differentiate through it to second order.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class AnalyticPolar:
    cl0: float = 0.0
    cl_alpha_per_rad: float = 2.0 * np.pi
    cd0: float = 0.005
    cd1_per_rad: float = 0.0
    cd2_per_rad2: float = 0.5

    def coefficients(self, alpha_rad, ops):
        """(Cl, Cd) at α."""
        cl = self.cl0 + self.cl_alpha_per_rad * alpha_rad
        cd = self.cd0 + self.cd1_per_rad * alpha_rad + self.cd2_per_rad2 * alpha_rad**2
        return cl, cd


PIECE_ROWS = 28   # per station: breakpoints b0..b3, then 3 pieces × (Cl c0..c3, Cd c0..c3)


@dataclass(frozen=True)
class LocalPiecesPolar:
    """A table polar's own cubic spline pieces around each station's current α, given as data
    (``PIECE_ROWS`` rows, e.g. CasADi symbols; see ``TablePolar.local_pieces``): three
    consecutive knot intervals [b0, b1), [b1, b2), [b2, b3], each polynomial in powers of
    (α − midpoint of its interval). This is the spline itself, not a fit: exact while α stays
    in [b0, b3] (the simulator's compiled step checks that and redoes a step that left it).
    Evaluating it is a few multiply-adds instead of a spline search (evtol_planner/sim/kernel.py)."""

    data: tuple                  # PIECE_ROWS entries
    alpha_range_rad: tuple       # the table's α range (clamped outside, as TablePolar)

    def coefficients(self, alpha_rad, ops):
        lo, hi = self.alpha_range_rad
        a = ops.fmin(ops.fmax(alpha_rad, lo), hi)
        b = self.data[:4]

        def piece(k, which):
            c = self.data[4 + 8 * k + 4 * which: 8 + 8 * k + 4 * which]
            d = a - 0.5 * (b[k] + b[k + 1])
            return ((c[3] * d + c[2]) * d + c[1]) * d + c[0]

        cl, cd = (ops.where(a < b[1], piece(0, j), ops.where(a < b[2], piece(1, j), piece(2, j))) for j in (0, 1))
        return cl, cd

    def margin(self, alpha_rad, ops):
        """How far the clamped α lies inside [b0, b3] (negative: outside, pieces stale)."""
        lo, hi = self.alpha_range_rad
        a = ops.fmin(ops.fmax(alpha_rad, lo), hi)
        return ops.fmin(a - self.data[0], self.data[3] - a)


@dataclass(frozen=True)
class IndexedPiecesPolar:
    """A table polar evaluated from its own cubic pieces (``TablePolar._piece_table``), each
    α's knot interval found by a binary search (CasADi's ``low``) and its coefficients gathered
    by that index: the spline itself, over the whole table, as CasADi MX vector arithmetic
    (the simulator's edgewise kernel, where α sweeps the polar over azimuth)."""

    polar: "TablePolar"

    def coefficients(self, alpha_rad, ops):
        import casadi as ca

        breaks, coeffs = self.polar._piece_table()
        lo, hi = self.polar.alpha_range_rad
        a = ops.fmin(ops.fmax(alpha_rad, lo), hi)
        index = ca.fmin(ca.fmax(ca.low(ca.DM(breaks), a), 0), len(breaks) - 2)
        d = a - ca.MX(ca.DM(0.5 * (breaks[:-1] + breaks[1:])))[index]

        def value(which):
            c = [ca.MX(ca.DM(coeffs[which, k]))[index] for k in range(4)]
            return ((c[3] * d + c[2]) * d + c[1]) * d + c[0]
        return value(0), value(1)


class PolarTableError(ValueError):
    pass


@dataclass(frozen=True, eq=False)
class TablePolar:
    alpha_rad: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    source: str = "table"
    _splines: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        alpha, cl, cd = (np.asarray(v, dtype=float) for v in (self.alpha_rad, self.cl, self.cd))
        where = f"airfoil table ({self.source})"
        if not (alpha.ndim == cl.ndim == cd.ndim == 1):
            raise PolarTableError(f"{where}: alpha, cl and cd must be 1-D lists")
        if not (len(alpha) == len(cl) == len(cd)):
            raise PolarTableError(
                f"{where}: alpha, cl, cd must have equal lengths (got {len(alpha)}, {len(cl)}, {len(cd)})")
        if len(alpha) < 4:
            raise PolarTableError(f"{where}: needs at least 4 rows for a cubic spline, got {len(alpha)}")
        for name, values in (("alpha", alpha), ("cl", cl), ("cd", cd)):
            if not np.all(np.isfinite(values)):
                raise PolarTableError(f"{where}: field '{name}' contains NaN or inf")
        if np.any(np.diff(alpha) <= 0):
            bad = int(np.argmax(np.diff(alpha) <= 0))
            raise PolarTableError(
                f"{where}: field 'alpha' must be strictly increasing (row {bad + 1} → {bad + 2})")
        if np.any(cd <= 0):
            raise PolarTableError(f"{where}: field 'cd' must be > 0 everywhere")
        from scipy.interpolate import make_interp_spline

        object.__setattr__(self, "alpha_rad", alpha)
        object.__setattr__(self, "cl", cl)
        object.__setattr__(self, "cd", cd)
        object.__setattr__(self, "_splines", (make_interp_spline(alpha, cl, k=3),
                                              make_interp_spline(alpha, cd, k=3)))
        object.__setattr__(self, "_casadi_functions", None)
        object.__setattr__(self, "_pieces", None)

    @property
    def alpha_range_rad(self):
        return float(self.alpha_rad[0]), float(self.alpha_rad[-1])

    def _casadi(self):
        if self._casadi_functions is None:
            import casadi as ca

            a = ca.MX.sym("alpha")
            outs = [ca.bspline(a, ca.DM(s.c).T, [list(s.t)], [3], 1, {}) for s in self._splines]
            object.__setattr__(self, "_casadi_functions",
                               ca.Function("airfoil_polar", [a], outs, ["alpha"], ["cl", "cd"],
                                           {"never_inline": True}))
        return self._casadi_functions

    def _piece_table(self):
        """Breakpoints (the spline's distinct knots) and, per knot interval, the power
        coefficients of Cl and Cd about the interval's midpoint (exact: the spline is cubic there)."""
        if self._pieces is None:
            breaks = np.unique(self._splines[0].t)
            mid = 0.5 * (breaks[:-1] + breaks[1:])
            factorial = (1.0, 1.0, 2.0, 6.0)
            coeffs = np.array([[spline(mid, order) / factorial[order] for order in range(4)]
                               for spline in self._splines])          # (2 polars, 4 powers, intervals)
            object.__setattr__(self, "_pieces", (breaks, coeffs))
        return self._pieces

    def local_pieces(self, alpha_rad) -> np.ndarray:
        """(PIECE_ROWS, n) data of ``LocalPiecesPolar`` for each α in the 1-D ``alpha_rad``: the
        knot interval holding α (clamped to the table) and its two neighbours."""
        breaks, coeffs = self._piece_table()
        n_int = len(breaks) - 1
        a = np.minimum(np.maximum(np.asarray(alpha_rad, dtype=float), breaks[0]), breaks[-1])
        i = np.minimum(np.searchsorted(breaks, a, side="right") - 1, n_int - 1)
        start = np.minimum(np.maximum(i - 1, 0), n_int - 3)
        windows = start[None, :] + np.arange(3)[:, None]                      # (3 pieces, n)
        # rows: 4 breakpoints, then per piece Cl c0..c3 and Cd c0..c3
        per_piece = coeffs[:, :, windows].transpose(2, 0, 1, 3).reshape(24, len(a))
        return np.concatenate([breaks[np.append(windows, windows[-1:] + 1, axis=0)], per_piece])

    def coefficients(self, alpha_rad, ops):
        """(Cl, Cd) at α, clamped to the table's α range (a full −180°..180° table never clamps)."""
        lo, hi = self.alpha_range_rad
        a = ops.fmin(ops.fmax(alpha_rad, lo), hi)
        if ops.name == "numpy":
            return self._splines[0](a), self._splines[1](a)
        fn = self._casadi()
        n = a.shape[0]
        cl, cd = fn.map(n)(a.T)
        return cl.T, cd.T


def load_polar_file(path) -> TablePolar:
    """Reads a whitespace/comma separated table with columns alpha_deg cl cd (# comments)."""
    rows = []
    with open(path) as fh:
        for line_number, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].replace(",", " ").strip()
            if not text:
                continue
            parts = text.split()
            try:
                values = [float(p) for p in parts[:3]]
            except ValueError:
                if not rows:  # a header line
                    continue
                raise PolarTableError(f"{path}:{line_number}: expected numbers 'alpha_deg cl cd', got {line.strip()!r}")
            if len(values) < 3:
                raise PolarTableError(f"{path}:{line_number}: expected 3 columns 'alpha_deg cl cd'")
            rows.append(values)
    if not rows:
        raise PolarTableError(f"{path}: no rows found")
    data = np.array(rows)
    return TablePolar(np.radians(data[:, 0]), data[:, 1], data[:, 2], source=str(path))
