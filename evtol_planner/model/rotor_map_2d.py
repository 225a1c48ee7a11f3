"""Rotor maps in edgewise flow: the azimuthal BEM of ``edgewise.py`` reduced, exactly, to
functions of two angles.

The edgewise BEM is homogeneous in (V_x, V_e, Ω_a R) as the axial one is (rotor_map.py): the
polar has no Reynolds or Mach number, Drees's coefficients depend on μ and the wake skew, and
every balance scales with the square of the speeds. With the advance angle ψ of rotor_map.py,
the edgewise angle χ and the reference speed s_e,

    ψ = atan2(V_x, Ω_a R),   χ = atan2(V_e, √(V_x² + (Ω_a R)²)),   s_e² = V_x² + V_e² + (Ω_a R)²,

    T = ρ s_e² πR² c_T(ψ, χ),   Q = ρ s_e² πR³ c_Q(ψ, χ),   H = ρ s_e² πR² c_H(ψ, χ),

χ ∈ (−π/2, π/2) signed with V_e: c_T and c_Q are even in χ and c_H is odd (the H-force runs
with the edgewise stream, edgewise.py). At χ = 0, s_e = s and the map is the axial one.

The fit is the axial map plus an increment: c_T(ψ, χ) = c_T¹(ψ) + Δc_T(ψ, χ) (c_Q alike,
c_Q⁺ = c_Q⁺¹ + Δc_Q for the power limits, c_H = Δc_H). The edgewise BEM
(``edgewise.edgewise_loads_march``) is tabulated on a ψ × χ grid; at each χ > 0 row the
increment over the axial *fit*, Δ_j(ψ) = c_T(ψ, χ_j) − c_T¹(ψ), is least-squares fitted along ψ
on the axial map's own knots, then the rows are interpolated along χ over the grid mirrored
to −χ (cubic): a tensor-product cubic spline, C². Because c_T¹ is a spline on those knots, the
least-squares projection reproduces it, and at every row the map is the least-squares fit of
that row itself: the axial BEM's steps near its folds (which c_T¹ follows) do not leak into
the edgewise rows (test_rotor_map_2d.py). The χ = 0 row of Δ is zero, so the map reduces to
the axial one there (1e-12).
Where the annulus balances have no converged solution (the vortex-ring state: descent at
small χ), the table is interpolated along χ between the converged points of its ψ row.
"""
from __future__ import annotations

import hashlib
import pickle
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io import cache_dir
from .backend import NUMPY
from .bem import Rotor, aerodynamic_speed_rad_s
from .edgewise import AZIMUTH_POINTS, DREES_MU_MAX, edgewise_loads_march
from .rotor_map import (KNOT_STEP_RAD, PSI_LIMIT_RAD, RotorMap, _cache_key, advance_angle_rad, cached_table,
                        rotor_map)

PSI_STEP_RAD = 0.005          # table along ψ: two samples per knot interval of the axial map's
CHI_STEP_RAD = 0.05           # table and interpolation along χ, up to CHI_UNIFORM_RAD
CHI_UNIFORM_RAD = 1.55        # V_e = 48 √(V_x² + (Ω_a R)²)
# then one row at the limit, V_e = 1000 √(V_x² + (Ω_a R)²): a lift rotor stopped in the cruise
# stream (χ 1.53 at the nominal plan's end) lies inside the table, and the hold beyond it (where
# the map's χ-derivatives are 0: a kink) is the sliver Ω_a R < 1e-3 V_e at V_x = 0
CHI_LIMIT_RAD = 0.5 * np.pi - 1e-3
TABLE_SUBSTEPS = 2            # Newton continuations per χ step of the table
TABLE_NEWTON_ITERATIONS = 12  # at most, per continuation
MAP_2D_VERSION = 4            # part of the cache key: bump when the table's construction changes
TAYLOR_TERMS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))   # ∂ψ^a ∂χ^b of each coefficient
COEFFICIENTS = ("c_thrust", "c_torque", "c_torque_upper", "c_h_force")
PART_LOADS = ("thrust_n", "torque_nm", "h_force_n", "converged")     # a table part's arrays (EdgewiseLoads names)
INCREMENTS = ("c_thrust", "c_torque", "c_h_force")                  # Δ splines (c_Q⁺ shares c_Q's)


def edgewise_angle_rad(omega_rad_s, axial_speed_m_s, edgewise_speed_m_s, radius_m, ops=NUMPY):
    """χ = atan2(V_e, √(V_x² + (Ω_a R)²)): 0 in axial flow, → ±π/2 for a stopped rotor edgewise."""
    base = ops.sqrt(axial_speed_m_s**2 + (aerodynamic_speed_rad_s(omega_rad_s, ops) * radius_m) ** 2)
    return ops.arctan2(edgewise_speed_m_s, base)


def edgewise_reference_speed_squared_m2_s2(omega_rad_s, axial_speed_m_s, edgewise_speed_m_s, radius_m, ops=NUMPY):
    """s_e² = V_x² + V_e² + (Ω_a R)², the speed the loads scale with."""
    return axial_speed_m_s**2 + edgewise_speed_m_s**2 + (aerodynamic_speed_rad_s(omega_rad_s, ops) * radius_m) ** 2


def table_chi_rad() -> np.ndarray:
    """The table's χ rows: every CHI_STEP_RAD from 0 to CHI_UNIFORM_RAD, then CHI_LIMIT_RAD."""
    uniform = np.linspace(0.0, CHI_UNIFORM_RAD, int(round(CHI_UNIFORM_RAD / CHI_STEP_RAD)) + 1)
    return np.append(uniform, CHI_LIMIT_RAD)


def tabulate_edgewise_coefficients(rotor: Rotor, radius_m: float, psi_rad, chi_rad, progress=None, workers=1):
    """(c_T, c_Q, c_H, converged), each (χ, ψ), from the edgewise BEM at ρ = 1, marched in χ
    from the axial BEM (χ_0 = 0) at Ω ≥ 4 rad/s, where Ω_a = Ω and the scaling is exact.
    Each ψ column marches on its own, so with ``workers`` > 1 the columns are split into that
    many contiguous parts, each marched in a process of its own (the same values: the Newton
    steps are elementwise). ``progress(rows done, rows)`` after each χ row (of the first part)."""
    psi, chi = np.asarray(psi_rad, dtype=float), np.asarray(chi_rad, dtype=float)
    base = np.maximum(100.0, 4.0 * radius_m / np.cos(psi))        # √(V_x² + (ΩR)²)
    omega, axial = base * np.cos(psi) / radius_m, base * np.sin(psi)
    edgewise = base[None, :] * np.tan(chi)[:, None]
    parts = np.array_split(np.arange(len(psi)), max(1, min(int(workers), len(psi))))
    loads = (_march_in_processes(rotor, radius_m, omega, axial, edgewise, parts, progress) if len(parts) > 1
             else _march_part(rotor, radius_m, omega, axial, edgewise, progress))
    area = np.pi * radius_m**2
    s2 = (base[None, :] / np.cos(chi)[:, None]) ** 2
    thrust, torque, h_force, converged = loads
    return thrust / (s2 * area), torque / (s2 * area * radius_m), h_force / (s2 * area), converged


def _march_part(rotor, radius_m, omega, axial, edgewise, progress=None):
    """(T, Q, H, converged), each (χ, points), of ``edgewise_loads_march`` over these points."""
    columns = edgewise_loads_march(rotor, omega, axial, edgewise, radius_m=radius_m, substeps=TABLE_SUBSTEPS,
                                   iterations=TABLE_NEWTON_ITERATIONS, progress=progress)
    return tuple(np.array([getattr(c, name) for c in columns]) for name in PART_LOADS)


def _march_in_processes(rotor, radius_m, omega, axial, edgewise, parts, progress):
    """``_march_part`` of each part of the points in a Python process of its own (this module
    run as a script: nothing of the caller's main module is imported again, and a caller with
    threads, as a ROS node, is not forked), the first part's rows reported through
    ``progress`` as they finish; the parts joined along the points. A part whose process
    cannot start or fails is marched here instead, with the same result, and said in one line on stderr (the
    process's own output is discarded: no traceback reaches the user)."""
    rows = edgewise.shape[0]
    with tempfile.TemporaryDirectory(prefix="evtol-table-") as tmp:
        procs, outs = [], []
        try:
            for k, i in enumerate(parts):
                job, out = Path(tmp) / f"part{k}.pickle", Path(tmp) / f"part{k}.npz"
                job.write_bytes(pickle.dumps((rotor, radius_m, omega[i], axial[i], edgewise[:, i])))
                try:
                    procs.append(subprocess.Popen([sys.executable, "-m", __name__, str(job), str(out)], text=True,
                                                  stdout=subprocess.PIPE if k == 0 else subprocess.DEVNULL,
                                                  stderr=subprocess.DEVNULL))
                except OSError:            # no process: the part is marched here below
                    procs.append(None)
                outs.append(out)
            for line in procs[0].stdout if procs[0] is not None else ():   # the first part's rows, as they finish
                if progress is not None and line.strip().isdigit():
                    progress(int(line), rows)
            codes = [None if proc is None else proc.wait() for proc in procs]
        finally:
            for proc in procs:
                if proc is not None and proc.poll() is None:
                    proc.kill()
                    proc.wait()
        results = []
        for k, (code, out, i) in enumerate(zip(codes, outs, parts)):
            if code == 0 and out.exists():
                with np.load(out) as data:
                    results.append(tuple(data[n] for n in PART_LOADS))
            else:
                how = "could not start" if code is None else f"ended with exit code {code}"
                print(f"evtol-transition: tabulation part {k + 1}/{len(parts)} {how}; marching its {len(i)} "
                      f"columns here", file=sys.stderr, flush=True)
                results.append(_march_part(rotor, radius_m, omega[i], axial[i], edgewise[:, i]))
    return tuple(np.concatenate([r[n] for r in results], axis=1) for n in range(4))


def _march_job(job: str, out: str) -> None:
    """One part of a table (``_march_in_processes``): the inputs pickled at ``job``, the loads
    written to ``out`` (.npz), each finished row's count on stdout."""
    rotor, radius_m, omega, axial, edgewise = pickle.loads(Path(job).read_bytes())
    loads = _march_part(rotor, radius_m, omega, axial, edgewise, lambda done, rows: print(done, flush=True))
    np.savez(out, **dict(zip(PART_LOADS, loads)))


def _filled(values, converged, chi):
    """Each ψ row's unconverged points interpolated along χ between its converged ones."""
    out = values.copy()
    for i in range(values.shape[1]):
        ok = converged[:, i]
        if not ok.all():
            out[~ok, i] = np.interp(chi[~ok], chi[ok], values[ok, i])
    return out


@dataclass(frozen=True, eq=False)
class EdgewiseRotorMap:
    """c_T, c_Q, c_Q⁺ and c_H over (ψ, χ) of one rotor at tip radius ``radius_m``: the axial
    map plus the tensor-product increment (module docstring)."""

    axial: RotorMap
    psi_rad: np.ndarray            # table grid along ψ
    chi_rad: np.ndarray            # table grid along χ ≥ 0, from 0
    thrust_coefficient: np.ndarray  # (χ, ψ)
    torque_coefficient: np.ndarray
    h_force_coefficient: np.ndarray
    converged: np.ndarray
    psi_knot_step_rad: float = KNOT_STEP_RAD   # the axial map's (a coarser one for quick test tables)
    _increments: tuple = field(init=False, repr=False)   # (t_ψ, t_χ, {name: D (χ coef, ψ coef)})
    _tensor: object = field(init=False, repr=False)      # the three Δ splines as one NdBSpline over (χ, ψ)

    @property
    def radius_m(self) -> float:
        return self.axial.radius_m

    def __post_init__(self):
        from scipy.interpolate import NdBSpline, make_interp_spline, make_lsq_spline

        psi, chi = self.psi_rad, self.chi_rad
        step = self.psi_knot_step_rad
        inner = np.arange(psi[0] + step, psi[-1] - 0.5 * step, step)
        t_psi = np.concatenate([[psi[0]] * 4, inner, [psi[-1]] * 4])
        mirrored = np.concatenate([-chi[:0:-1], chi])
        axial_t, axial_q = self.axial.coefficients(psi)
        increments = {}
        for name, table, axial, parity in (("c_thrust", self.thrust_coefficient, axial_t, 1.0),
                                           ("c_torque", self.torque_coefficient, axial_q, 1.0),
                                           ("c_h_force", self.h_force_coefficient, 0.0, -1.0)):
            delta = _filled(table, self.converged, chi) - axial   # over the axial fit, not the χ = 0 row
            delta[0] = 0.0
            along_psi = make_lsq_spline(psi, delta.T, t_psi, k=3).c          # (ψ coef, χ)
            both = np.concatenate([parity * along_psi[:, :0:-1], along_psi], axis=1)
            spline = make_interp_spline(mirrored, both.T, k=3)               # along χ
            increments[name] = spline.c
        object.__setattr__(self, "_increments", (t_psi, spline.t, increments))
        object.__setattr__(self, "_tensor", NdBSpline((spline.t, t_psi), np.stack([increments[n] for n in INCREMENTS], -1),
                                                      3, extrapolate=False))

    def coefficients(self, psi_rad, chi_rad):
        """(c_T, c_Q, c_H) of the fit at (ψ, χ) (clamped to the table)."""
        psi = np.clip(np.asarray(psi_rad, dtype=float), self.psi_rad[0], self.psi_rad[-1])
        chi = np.clip(np.asarray(chi_rad, dtype=float), -self.chi_rad[-1], self.chi_rad[-1])
        psi, chi = np.broadcast_arrays(psi, chi)
        shape = psi.shape
        psi, chi = psi.ravel(), chi.ravel()
        c_t, c_q = self.axial.coefficients(psi)
        d_t, d_q, d_h = self._tensor(np.stack([chi, psi], axis=-1)).T     # the Δ splines, INCREMENTS order
        return tuple(v.reshape(shape) for v in (c_t + d_t, c_q + d_q, d_h))

    def loads(self, omega_rad_s, axial_speed_m_s, edgewise_speed_m_s, density_kg_m3):
        """(T, Q, P, H) from the fit, numeric: T = ρ s_e² πR² c_T(ψ, χ) (module docstring)."""
        return self._loads(self.coefficients, np.asarray(omega_rad_s, dtype=float), axial_speed_m_s,
                           edgewise_speed_m_s, density_kg_m3, NUMPY)

    def loads_function(self):
        """(Ω, V_x, V_e, ρ) → (T, Q, P, H) as ``loads``, one CasADi function of the same
        definitions (``casadi_function`` for the coefficients): ~60 µs a point from Python,
        where ``loads`` pays numpy's overhead on scalars (the tracking law's use)."""
        cached = getattr(self, "_loads_function", None)
        if cached is None:
            import casadi as ca

            from .backend import CASADI

            spline = self.casadi_function()

            def coefficients(psi, chi):
                c_t, c_q, _, c_h = spline(psi, chi)
                return c_t, c_q, c_h
            point = [ca.MX.sym(n) for n in ("omega", "axial", "edgewise", "rho")]
            cached = ca.Function("rotor_map_2d_loads", point, list(self._loads(coefficients, *point, CASADI)))
            object.__setattr__(self, "_loads_function", cached)
        return cached

    def _loads(self, coefficients, omega, axial, edgewise, rho, ops):
        """``loads`` over the back end ``ops``, from ``coefficients(ψ, χ)`` → (c_T, c_Q, c_H)."""
        radius = self.radius_m
        c_t, c_q, c_h = coefficients(advance_angle_rad(omega, axial, radius, ops),
                                     edgewise_angle_rad(omega, axial, edgewise, radius, ops))
        force = rho * np.pi * radius**2 * edgewise_reference_speed_squared_m2_s2(omega, axial, edgewise, radius, ops)
        torque = force * radius * c_q
        return force * c_t, torque, torque * omega, force * c_h

    def _bspline(self, ca, x, a, b):
        """∂ψ^a ∂χ^b of (Δc_T, Δc_Q, Δc_H) at x = (ψ, χ) clamped: one casadi.bspline of the three
        derivative splines, which share their knots and degrees."""
        from scipy.interpolate import BSpline

        t_psi, t_chi, d = self._increments
        flats = []
        for name in INCREMENTS:
            coef, tp, tc = d[name].T, t_psi, t_chi             # (ψ coef, χ coef)
            if a:
                s = BSpline(t_psi, coef, 3).derivative(a)
                tp, coef = s.t, s.c[:len(s.t) - s.k - 1]
            if b:
                s = BSpline(t_chi, coef.T, 3).derivative(b)
                tc, coef = s.t, s.c[:len(s.t) - s.k - 1].T
            flats.append(np.asarray(coef).ravel(order="F"))   # the first dimension varies fastest
        # with m outputs, the output index varies fastest
        coefficients = ca.DM(np.stack(flats, axis=-1).ravel()).T
        return ca.vertsplit(ca.bspline(x, coefficients, [list(tp), list(tc)], [3 - a, 3 - b], len(INCREMENTS), {}))

    def taylor_function(self):
        """(ψ, χ) → for c_T, c_Q, c_Q⁺ and c_H in turn, the value and the derivatives of
        TAYLOR_TERMS at (ψ, χ) (clamped to the table; a derivative is 0 along a direction
        outside it, where the value is held). The optimizer's point data (model.symbolic)."""
        cached = getattr(self, "_taylor_function", None)
        if cached is None:
            import casadi as ca

            psi, chi = ca.MX.sym("psi"), ca.MX.sym("chi")
            lo, hi, top = float(self.psi_rad[0]), float(self.psi_rad[-1]), float(self.chi_rad[-1])
            x = ca.vertcat(ca.fmin(ca.fmax(psi, lo), hi), ca.fmin(ca.fmax(chi, -top), top))
            inside = ((psi >= lo) * (psi <= hi), (chi >= -top) * (chi <= top))
            axial = self.axial.taylor_function()(psi)        # c_T, c_T', c_T'', c_Q…, c_Q⁺…
            terms = {}
            for a, b in TAYLOR_TERMS:
                held = (inside[0] if a else 1) * (inside[1] if b else 1)
                terms[a, b] = [value * held for value in self._bspline(ca, x, a, b)]
            outs = []
            for k, name in enumerate(COEFFICIENTS):
                delta = INCREMENTS.index("c_torque" if name == "c_torque_upper" else name)
                for a, b in TAYLOR_TERMS:
                    value = terms[a, b][delta]
                    if k < 3 and b == 0:
                        value = value + axial[3 * k + a]
                    outs.append(value)
            cached = ca.Function("rotor_map_2d_taylor", [psi, chi], outs, {"never_inline": True})
            object.__setattr__(self, "_taylor_function", cached)
        return cached

    def casadi_function(self):
        """(ψ, χ) → (c_T, c_Q, c_Q⁺, c_H), the values of ``taylor_function``."""
        cached = getattr(self, "_casadi_function", None)
        if cached is None:
            import casadi as ca

            psi, chi = ca.MX.sym("psi"), ca.MX.sym("chi")
            values = self.taylor_function()(psi, chi)[::len(TAYLOR_TERMS)]
            cached = ca.Function("rotor_map_2d", [psi, chi], values, ["psi", "chi"], list(COEFFICIENTS),
                                 {"never_inline": True})
            object.__setattr__(self, "_casadi_function", cached)
        return cached


def table_workers() -> int:
    """Processes for a first tabulation: the cores this process may use (1 inside a daemonic
    worker, which may not start processes of its own)."""
    import multiprocessing
    import os

    if multiprocessing.current_process().daemon:
        return 1
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _cache_key_2d(rotor: Rotor, radius_m: float) -> str:
    parts = [_cache_key(rotor, radius_m), repr((PSI_STEP_RAD, CHI_LIMIT_RAD, CHI_UNIFORM_RAD, CHI_STEP_RAD,
                                                TABLE_SUBSTEPS, TABLE_NEWTON_ITERATIONS, AZIMUTH_POINTS,
                                                DREES_MU_MAX, MAP_2D_VERSION))]
    return hashlib.sha256("".join(parts).encode()).hexdigest()[:20]


_MAPS: dict = {}


def edgewise_rotor_map(rotor: Rotor, radius_m: float | None = None) -> EdgewiseRotorMap:
    """The edgewise map of ``rotor`` at tip radius ``radius_m`` (default its own): from
    memory, else from the on-disk cache (``io.cache_dir``), else tabulated now (~9 min of one
    core, spread over ``table_workers()`` processes; its progress on stderr) and cached
    (written atomically)."""
    radius = float(rotor.radius_m if radius_m is None else radius_m)
    key = _cache_key_2d(rotor, radius)
    if key in _MAPS:
        return _MAPS[key]
    names = ("psi", "chi", "c_thrust", "c_torque", "c_h_force", "converged")

    path = cache_dir() / f"rotor_map_2d_{key}.npz"

    def build():
        # the only slow first use on a machine: said on stderr, with its progress
        psi = np.linspace(-PSI_LIMIT_RAD, PSI_LIMIT_RAD, int(round(2 * PSI_LIMIT_RAD / PSI_STEP_RAD)) + 1)
        chi = table_chi_rad()
        start, workers = time.monotonic(), table_workers()
        print(f"evtol-transition: tabulating the edgewise rotor map of a {rotor.blades}-blade rotor of radius "
              f"{radius:g} m ({len(psi)} x {len(chi)} points of the azimuthal BEM, ~9 min of one core, on "
              f"{workers} process{'es' if workers > 1 else ''}); once per machine, cached in {path}",
              file=sys.stderr, flush=True)

        def progress(done, rows):
            if done % 8 == 0 or done == rows:
                print(f"evtol-transition:   chi row {done}/{rows}, {time.monotonic() - start:.0f} s",
                      file=sys.stderr, flush=True)
        return (psi, chi, *tabulate_edgewise_coefficients(rotor, radius, psi, chi, progress, workers))
    table = cached_table(path, names, build)
    result = EdgewiseRotorMap(rotor_map(rotor, radius), *table)
    _MAPS[key] = result
    return result


def planner_rotor_loads(aircraft):
    """f(group, Ω, V_x, V_e, ρ) → (T, Q, P) of one rotor of ``group`` (0, 1: the lift pair; 2:
    the cruise rotor) from the planner's own maps: the axial ones (rotor_map.py, V_e unused) or,
    with ``rotor_flow: edgewise``, these over (ψ, χ). For the laws that invert the planner's
    rotor model (the tracking law, the pitch authority)."""
    edgewise = aircraft.rotor_flow == "edgewise"
    make = edgewise_rotor_map if edgewise else rotor_map
    maps = (make(aircraft.lift_rotor), make(aircraft.cruise_rotor))

    def loads(group, omega_rad_s, axial_speed_m_s, edgewise_speed_m_s, density_kg_m3):
        rotor_map_ = maps[0 if group < 2 else 1]
        if not edgewise:
            return rotor_map_.loads(omega_rad_s, axial_speed_m_s, density_kg_m3)
        point = (omega_rad_s, axial_speed_m_s, edgewise_speed_m_s, density_kg_m3)
        if all(np.ndim(v) == 0 for v in point):         # one point: the compiled form, 6x faster
            return tuple(float(v) for v in rotor_map_.loads_function()(*point)[:3])
        return rotor_map_.loads(*point)[:3]
    return loads


if __name__ == "__main__":          # one part of a table, run by _march_in_processes
    _march_job(*sys.argv[1:3])
