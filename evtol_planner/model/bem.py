"""Blade-element-momentum rotor model after Ruh & Hwang (paper ref 27; paper eqs 14–18, Table 2).

Structure follows the usual BEM split:
- ``Rotor``: blade geometry at radial stations (and how loads are integrated);
- ``inflow_residual``: the residual R(φ) of eq 14, zero at the inflow angle φ of each station;
- ``station_loads``: thrust and torque per unit span at a given φ (blade-element relations of
  Table 2, with the induced velocities of eqs 15–16);
- ``solve_inflow_angle``: the numeric solve, a vectorized bracketed (Illinois regula-falsi)
  search on φ ∈ (0, π/2) that cannot fail to converge; the CasADi back end instead makes φ an
  NLP variable with R(φ) = 0 as an equality constraint (see ``evtol_planner.ocp``).
Every function is written over an array namespace ``ops`` (numpy or CasADi), stations along
the last numpy axis / the rows of a CasADi column.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backend import NUMPY

PHI_EPS = 1e-7  # keeps sin φ away from 0 at the bracket ends
SPEED_FLOOR_RAD_S = 2.0  # below this the aerodynamic rotor speed is smoothly floored (see below)


def aerodynamic_speed_rad_s(omega_rad_s, ops=NUMPY):
    """Rotor speed seen by the blade sections: Ω itself for Ω ≥ Ω_f = 2 rad/s, and the C¹ blend
    (Ω² + Ω_f²)/(2Ω_f) ≥ Ω_f/2 below. A stopped rotor (the paper's final lift power = 0) then
    keeps a well-posed inflow angle (at Ω = 0 eq 14 degenerates to V_x·D = 0, where the induced
    velocities are 0/0); shaft power still uses the true Ω, so P = QΩ = 0 at Ω = 0."""
    return ops.where(omega_rad_s >= SPEED_FLOOR_RAD_S, omega_rad_s,
                     (omega_rad_s**2 + SPEED_FLOOR_RAD_S**2) / (2.0 * SPEED_FLOOR_RAD_S))


@dataclass(frozen=True, eq=False)
class Rotor:
    """One rotor: B blades, tip radius R, stations r (hub..tip) with chord and twist."""

    blades: int
    radius_m: float
    hub_radius_m: float
    r_m: np.ndarray
    chord_m: np.ndarray
    twist_rad: np.ndarray
    airfoil: object
    tip_loss: bool = True
    hub_loss: bool = True
    integration: str = "trapezoid"   # "trapezoid" or "cosine" over [hub, tip]; "rectangle"

    def __post_init__(self):
        for name in ("r_m", "chord_m", "twist_rad"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))

    def _is_end(self) -> np.ndarray:
        """Stations at the hub or the tip radius (to 1e-9 R): those are the zero-load ends."""
        tol = 1e-9 * self.radius_m
        return (np.abs(self.r_m - self.hub_radius_m) <= tol) | (np.abs(self.r_m - self.radius_m) <= tol)

    @property
    def evaluated(self) -> np.ndarray:
        """Indices of the stations where loads are evaluated. ``trapezoid`` and ``cosine``
        (CCBlade's convention) integrate over [hub_radius_m, radius_m] with zero load at the
        hub and the tip radii themselves (where the Prandtl factor is 0): every given station
        strictly inside is evaluated, and a given station at an end is that end.
        ``rectangle`` (the paper code's midpoint sums) evaluates every station."""
        if self.integration == "rectangle":
            return np.arange(len(self.r_m))
        return np.flatnonzero(~self._is_end())

    @property
    def num_evaluated(self) -> int:
        return len(self.evaluated)

    def normalized_stations(self):
        """(r/R, chord, twist, weight/R) at the evaluated stations; weights integrate over r.

        On the nodes [R_hub, evaluated stations…, R] with zero load at both ends:
        - ``trapezoid``: the trapezoid rule in r, weight (r_{i+1} − r_{i−1})/2;
        - ``cosine``: the trapezoid rule in θ, r = R_hub + (R − R_hub)(1 − cos θ)/2, weight
          (θ_{i+1} − θ_{i−1})/2 · (R − R_hub)/2 · sin θ_i. Near the tip the Prandtl factor
          makes the loads fall like √(R − r), which is smooth in θ: on cosine-spaced stations
          (``cosine_stations``) the default 16 (14 evaluated) are within 0.1 % of the
          converged hover loads, against 0.8 % for the trapezoid in r (docs/model.md)."""
        idx = self.evaluated
        r = self.r_m[idx]
        if self.integration == "rectangle":
            weights = np.full(len(r), self.r_m[1] - self.r_m[0])
        else:
            nodes = np.concatenate([[self.hub_radius_m], r, [self.radius_m]])
            if self.integration == "cosine":
                span = self.radius_m - self.hub_radius_m
                theta = np.arccos(np.clip(1.0 - 2.0 * (nodes - self.hub_radius_m) / span, -1.0, 1.0))
                weights = 0.5 * (theta[2:] - theta[:-2]) * 0.5 * span * np.sin(theta[1:-1])
            else:
                weights = 0.5 * (nodes[2:] - nodes[:-2])
        return r / self.radius_m, self.chord_m[idx], self.twist_rad[idx], weights / self.radius_m

    def with_stations(self, r_m, integration: str | None = None) -> "Rotor":
        """The same blade at other stations ``r_m`` (within the given ones' span): chord and twist
        linear between the given stations, so a linear blade stays exactly linear."""
        r = np.asarray(r_m, dtype=float)
        return Rotor(self.blades, self.radius_m, self.hub_radius_m, r, np.interp(r, self.r_m, self.chord_m),
                     np.interp(r, self.r_m, self.twist_rad), self.airfoil, self.tip_loss, self.hub_loss,
                     self.integration if integration is None else integration)

    def with_radius(self, radius_m: float) -> "Rotor":
        """The same blade scaled radially to a new tip radius (chord and twist kept)."""
        s = radius_m / self.radius_m
        return Rotor(self.blades, radius_m, self.hub_radius_m * s, self.r_m * s, self.chord_m,
                     self.twist_rad, self.airfoil, self.tip_loss, self.hub_loss, self.integration)


@dataclass(frozen=True)
class StationGeometry:
    """Station arrays of a rotor at a (possibly symbolic) tip radius."""

    r: object
    chord: object
    twist: object
    weight: object
    radius: object
    hub_radius: object
    blades: int


def station_geometry(rotor: Rotor, radius_m=None, column=False) -> StationGeometry:
    """Geometry at tip radius ``radius_m`` (default: the rotor's own). ``column`` returns CasADi
    column vectors (for symbolic radius)."""
    radius = rotor.radius_m if radius_m is None else radius_m
    r_norm, chord, twist, w_norm = rotor.normalized_stations()
    if column:
        import casadi as ca

        r_norm, chord, twist, w_norm = (ca.DM(v) for v in (r_norm, chord, twist, w_norm))
    hub = rotor.hub_radius_m / rotor.radius_m * radius
    return StationGeometry(r_norm * radius, chord, twist, w_norm * radius, radius, hub, rotor.blades)


def cosine_stations(hub_radius_m: float, radius_m: float, count: int) -> np.ndarray:
    """``count`` stations from the hub to the tip, both included (they are the zero-load ends),
    r_i = R_hub + (R − R_hub)(1 − cos θ_i)/2 with θ_i = iπ/(count − 1): clustered at the hub
    and the tip, where the loads change fastest."""
    theta = np.pi * np.arange(count) / (count - 1)
    return hub_radius_m + (radius_m - hub_radius_m) * 0.5 * (1.0 - np.cos(theta))


def blade_solidity(blades, chord_m, r_m, ops=NUMPY):
    """Eq 17, σ = B c / (2π r)."""
    return blades * chord_m / (2.0 * ops.pi * r_m)


def prandtl_loss_factor(phi, geom: StationGeometry, tip_loss: bool, hub_loss: bool, ops=NUMPY):
    """Prandtl tip and hub loss F = F_tip·F_hub, F = (2/π) acos(exp(−f)),
    f_tip = B/2 (R − r)/(r sin φ), f_hub = B/2 (r − R_hub)/(R_hub sin φ)."""
    sin_phi = ops.fabs(ops.sin(phi))
    factor = 1.0
    if tip_loss:
        f_tip = 0.5 * geom.blades * (geom.radius - geom.r) / (geom.r * sin_phi)
        factor = factor * (2.0 / ops.pi) * ops.arccos(ops.exp(-f_tip))
    if hub_loss:
        f_hub = 0.5 * geom.blades * (geom.r - geom.hub_radius) / (geom.hub_radius * sin_phi)
        factor = factor * (2.0 / ops.pi) * ops.arccos(ops.exp(-f_hub))
    return factor


def _section_state(phi, omega_rad_s, axial_speed_m_s, rotor: Rotor, geom: StationGeometry, ops):
    vt = aerodynamic_speed_rad_s(omega_rad_s, ops) * geom.r   # eq 18 at each station, V_θ = Ω r
    sigma = blade_solidity(geom.blades, geom.chord, geom.r, ops)
    alpha = geom.twist - phi
    cl, cd = rotor.airfoil.coefficients(alpha, ops)
    c_x = cl * ops.cos(phi) - cd * ops.sin(phi)       # axial (thrust) coefficient
    c_theta = cl * ops.sin(phi) + cd * ops.cos(phi)   # tangential (torque) coefficient
    loss = prandtl_loss_factor(phi, geom, rotor.tip_loss, rotor.hub_loss, ops)
    return vt, sigma, c_x, c_theta, loss


def inflow_residual(phi, omega_rad_s, axial_speed_m_s, rotor: Rotor, geom: StationGeometry, ops=NUMPY):
    """Eq 14 multiplied by V_θ (Ruh & Hwang's form, with the loss factor F):
    R(φ) = V_θ (σ C_x − 4F sin²φ) + V_x (4F sin φ cos φ + σ C_θ). Units m/s."""
    vt, sigma, c_x, c_theta, loss = _section_state(phi, omega_rad_s, axial_speed_m_s, rotor, geom, ops)
    sin_phi, cos_phi = ops.sin(phi), ops.cos(phi)
    return (vt * (sigma * c_x - 4.0 * loss * sin_phi**2)
            + axial_speed_m_s * (4.0 * loss * sin_phi * cos_phi + sigma * c_theta))


def station_loads(phi, omega_rad_s, axial_speed_m_s, density_kg_m3, rotor: Rotor,
                  geom: StationGeometry, ops=NUMPY):
    """Thrust and torque per unit span (N/m, N·m/m) at inflow angle φ.

    Induced velocities from eqs 15–16 (with loss factor F): with D = 4F sin φ cos φ + σ C_θ,
    u_x = 4F V_θ sin²φ / D and u_θ = 2σ C_θ V_θ / D; resultant W² = u_x² + (V_θ − u_θ/2)²;
    blade-element rows of Table 2: dT = ½ρW²Bc C_x dr, dQ = ½ρW²Bc C_θ r dr.
    At the root of R(φ) these equal the momentum rows of Table 2."""
    vt, sigma, c_x, c_theta, loss = _section_state(phi, omega_rad_s, axial_speed_m_s, rotor, geom, ops)
    sin_phi, cos_phi = ops.sin(phi), ops.cos(phi)
    denominator = 4.0 * loss * sin_phi * cos_phi + sigma * c_theta
    u_axial = 4.0 * loss * vt * sin_phi**2 / denominator
    u_tangential = 2.0 * sigma * c_theta * vt / denominator
    w_squared = u_axial**2 + (vt - 0.5 * u_tangential) ** 2
    per_span = 0.5 * density_kg_m3 * w_squared * geom.blades * geom.chord
    return per_span * c_x, per_span * c_theta * geom.r


def loads_without_induction(phi, omega_rad_s, axial_speed_m_s, density_kg_m3, rotor: Rotor, geom: StationGeometry):
    """Thrust and torque per unit span of the blade elements alone (no induced velocity):
    W² = V_x² + V_θ², dT = ½ρW²Bc C_x(φ), dQ = ½ρW²Bc C_θ(φ) r at the flow angle φ₀ =
    atan2(V_x, V_θ). Used only where momentum theory has no solution (a stopped rotor in deep
    descent): there the rotor acts as a set of stalled plates."""
    vt, _, c_x, c_theta, _ = _section_state(phi, omega_rad_s, axial_speed_m_s, rotor, geom, NUMPY)
    per_span = 0.5 * density_kg_m3 * (axial_speed_m_s**2 + vt**2) * geom.blades * geom.chord
    return per_span * c_x, per_span * c_theta * geom.r


def integrate_loads(thrust_per_span, torque_per_span, geom: StationGeometry, ops=NUMPY):
    """Thrust and torque of the rotor from the station loads and integration weights."""
    return ops.sum_stations(thrust_per_span * geom.weight), ops.sum_stations(torque_per_span * geom.weight)


@dataclass(frozen=True)
class RotorLoads:
    thrust_n: np.ndarray
    torque_nm: np.ndarray
    power_w: np.ndarray
    phi_rad: np.ndarray


SCAN_POINTS = 96   # grid that locates the first sign change of R on (0, π/2): 0.016 rad cells


def _scan_grid():
    return np.linspace(PHI_EPS, 0.5 * np.pi - PHI_EPS, SCAN_POINTS)


def propeller_root_cells(omega_rad_s, axial_speed_m_s, rotor: Rotor, geom: StationGeometry):
    """Where R(φ) changes sign on the scan grid of (0, π/2), per station.

    → (first_lo, first_hi, found, next_lo): the scan cell of the first (smallest-φ) root,
    whether there is one, and the lower end of the cell of the next root (π/2 where there is
    none). At low advance ratio with a stalling polar, R can have three roots on the inboard
    stations (hysteresis); the canonical solution, as in CCBlade's first-bracket search, is
    the smallest. [PHI_EPS, next_lo] contains exactly that one root."""
    omega = np.asarray(omega_rad_s, dtype=float)[..., None]
    vx = np.asarray(axial_speed_m_s, dtype=float)[..., None]
    shape = np.broadcast_shapes(omega.shape, vx.shape, np.shape(geom.r))
    grid = _scan_grid()
    values = inflow_residual(grid.reshape((-1,) + (1,) * len(shape)), omega, vx, rotor, geom)
    values = np.broadcast_to(values, (len(grid),) + shape)
    change = np.sign(values[:-1]) * np.sign(values[1:]) <= 0
    found = change.any(axis=0)
    first = np.argmax(change, axis=0)
    later = change & (np.arange(len(grid) - 1).reshape((-1,) + (1,) * len(shape)) > first)
    has_next = later.any(axis=0)
    nxt = np.argmax(later, axis=0)
    next_lo = np.where(has_next, grid[nxt], grid[-1])
    return grid[first], grid[first + 1], found, next_lo


def geometric_inflow_angle(omega_rad_s, axial_speed_m_s, geom: StationGeometry):
    """The flow angle without induction, φ₀ = atan2(V_x, V_θ) (V_θ = Ω r, floored as in
    ``aerodynamic_speed_rad_s``), per station."""
    omega = np.asarray(omega_rad_s, dtype=float)[..., None]
    vx = np.asarray(axial_speed_m_s, dtype=float)[..., None]
    return np.arctan2(vx, aerodynamic_speed_rad_s(omega) * geom.r)


def momentum_solution_exists(omega_rad_s, axial_speed_m_s, rotor: Rotor, geom: StationGeometry):
    """Whether R(φ) changes sign on (0, π/2) or (−π/2, 0), per station: false only in
    deep descent of a (nearly) stopped rotor (V_x ≪ 0, Ω r ≈ 0), where the flow comes
    from below and momentum theory has no solution (turbulent-wake/vortex-ring states)."""
    _, _, found, _ = propeller_root_cells(omega_rad_s, axial_speed_m_s, rotor, geom)
    r = lambda phi: inflow_residual(phi, np.asarray(omega_rad_s, dtype=float)[..., None],
                                    np.asarray(axial_speed_m_s, dtype=float)[..., None], rotor, geom)
    windmill = np.sign(r(-0.5 * np.pi + PHI_EPS)) * np.sign(r(-PHI_EPS)) <= 0
    return found | windmill


def solve_inflow_angle(omega_rad_s, axial_speed_m_s, rotor: Rotor, geom: StationGeometry,
                       tolerance_rad=1e-11, max_iterations=80, guess=None, guess_halfwidth_rad=0.02):
    """φ per station: ``inflow_angle_and_momentum`` without the mask."""
    return inflow_angle_and_momentum(omega_rad_s, axial_speed_m_s, rotor, geom, tolerance_rad, max_iterations,
                                     guess, guess_halfwidth_rad)[0]


def inflow_angle_and_momentum(omega_rad_s, axial_speed_m_s, rotor: Rotor, geom: StationGeometry,
                              tolerance_rad=1e-11, max_iterations=80, guess=None, guess_halfwidth_rad=0.02):
    """(φ, whether momentum theory has a solution) per station (the second is
    ``momentum_solution_exists``, found by the same bracket search at no extra cost).

    The canonical root of R(φ) per station by a bracketed Illinois regula-falsi search,
    vectorized.

    The root is the smallest φ in (0, π/2) (propeller/hover state; the first sign change on
    a 96-point scan, see ``propeller_root_cells``), so the solution is a function of the
    operating point alone, never of the history. Where R has no sign change there (e.g. a
    windmilling rotor) the bracket (−π/2, 0) is used; where it has none there either (a
    stopped rotor in deep descent: ``momentum_solution_exists``) the flow angle without
    induction (``geometric_inflow_angle``) is returned, and ``rotor_loads`` uses blade-element
    loads without induction there. The bracket always shrinks around a sign
    change, so the search cannot diverge. With ``guess`` (e.g. the previous time step's φ), the
    search starts from guess ± ``guess_halfwidth_rad`` where that lies in the canonical cell's
    neighbourhood below the next root and R changes sign on it (a few iterations).
    ``omega_rad_s`` and ``axial_speed_m_s`` broadcast against the leading axes."""
    omega = np.asarray(omega_rad_s, dtype=float)[..., None]
    vx = np.asarray(axial_speed_m_s, dtype=float)[..., None]
    shape = np.broadcast_shapes(omega.shape, vx.shape, np.shape(geom.r))

    def residual(phi):
        return inflow_residual(phi, omega, vx, rotor, geom)

    first_lo, first_hi, found, next_lo = propeller_root_cells(omega_rad_s, axial_speed_m_s, rotor, geom)
    lo = np.where(found, first_lo, PHI_EPS)
    hi = np.where(found, first_hi, 0.5 * np.pi - PHI_EPS)
    f_lo, f_hi = residual(lo), residual(hi)
    no_root = ~found
    if np.any(no_root):
        alt_lo = np.where(no_root, -0.5 * np.pi + PHI_EPS, lo)
        alt_hi = np.where(no_root, -PHI_EPS, hi)
        alt_flo, alt_fhi = residual(alt_lo), residual(alt_hi)
        use_alt = no_root & (np.sign(alt_flo) * np.sign(alt_fhi) <= 0)
        lo, hi = np.where(use_alt, alt_lo, lo), np.where(use_alt, alt_hi, hi)
        f_lo, f_hi = np.where(use_alt, alt_flo, f_lo), np.where(use_alt, alt_fhi, f_hi)
        no_root = no_root & ~use_alt        # no momentum solution at all
    if guess is not None and np.shape(guess) == shape:
        # only below the next root's cell, so the guess cannot select another branch
        upper = np.where(found, next_lo, hi)
        lower = np.where(found, PHI_EPS, lo)
        g_lo = np.clip(guess - guess_halfwidth_rad, lower, upper)
        g_hi = np.clip(guess + guess_halfwidth_rad, lower, upper)
        fg_lo, fg_hi = residual(g_lo), residual(g_hi)
        tight = (np.sign(fg_lo) * np.sign(fg_hi) <= 0) & (g_hi > g_lo)
        lo, hi = np.where(tight, g_lo, lo), np.where(tight, g_hi, hi)
        f_lo, f_hi = np.where(tight, fg_lo, f_lo), np.where(tight, fg_hi, f_hi)
    full_lo, full_hi, full_flo = lo, hi, f_lo
    a, fa, b, fb = lo, f_lo, hi, f_hi
    phi = 0.5 * (a + b)
    width_ref = np.abs(b - a)
    # converged where the bracket is below tolerance or R is zero to rounding (regula falsi
    # approaches from one side, so the residual test usually ends the search first); a station
    # that has converged is held there while the others go on (iterating on from an exact root,
    # fc = 0, a bisection step would leave it, and the bracket would lose the root)
    done_scale = 1e-14 * (np.abs(omega) * np.abs(geom.r) + np.abs(vx) + 1.0)
    done = np.zeros(shape, dtype=bool)
    for iteration in range(max_iterations):
        denom = fb - fa
        secant = b - fb * (b - a) / np.where(denom == 0.0, 1.0, denom)
        inside = (denom != 0.0) & (secant > np.minimum(a, b)) & (secant < np.maximum(a, b))
        # safeguard: every third step, bisect where the bracket has not halved since the last check
        if iteration % 3 == 2:
            inside = inside & ~(np.abs(b - a) > 0.5 * width_ref)
            width_ref = np.abs(b - a)
        c = np.where(inside, secant, 0.5 * (a + b))
        fc = residual(c)
        opposite = np.sign(fc) * np.sign(fb) < 0
        # Illinois: keep the bracket; halve the stale end's value when it is retained.
        a_new = np.where(opposite, b, a)
        fa_new = np.where(opposite, fb, 0.5 * fa)
        a, fa = np.where(done, a, a_new), np.where(done, fa, fa_new)
        b, fb = np.where(done, b, c), np.where(done, fb, fc)
        phi = np.where(done, phi, c)
        done = done | (np.abs(b - a) < tolerance_rad) | (np.abs(fb) <= done_scale)
        if np.all(done):
            break
    # Safety net: any station whose φ is not at a sign change of R is re-solved by plain
    # bisection on its full bracket (guaranteed; rarely needed, so cheap on average).
    scale = np.abs(omega) * np.abs(geom.r) + np.abs(vx) + 1.0
    f_phi = residual(phi)
    at_root = (np.abs(f_phi) <= 1e-9 * scale) | (
        np.sign(residual(phi - 1e-9)) * np.sign(residual(phi + 1e-9)) <= 0)
    if not np.all(at_root):
        a, b, fa = full_lo, full_hi, full_flo
        for _ in range(60):
            mid = 0.5 * (a + b)
            fm = residual(mid)
            left = np.sign(fm) * np.sign(fa) <= 0
            a, b, fa = np.where(left, a, mid), np.where(left, mid, b), np.where(left, fa, fm)
        phi = np.where(at_root, phi, 0.5 * (a + b))
    if np.any(no_root):
        phi = np.where(no_root, geometric_inflow_angle(omega_rad_s, axial_speed_m_s, geom), phi)
    return phi, ~np.broadcast_to(no_root, np.shape(phi))


def rotor_loads(rotor: Rotor, omega_rad_s, axial_speed_m_s, density_kg_m3, radius_m=None, phi_guess=None) -> RotorLoads:
    """Numeric BEM of one rotor: thrust, torque, power P = QΩ and the station inflow angles."""
    geom = station_geometry(rotor, radius_m)
    phi, exists = inflow_angle_and_momentum(omega_rad_s, axial_speed_m_s, rotor, geom, guess=phi_guess)
    omega = np.asarray(omega_rad_s, dtype=float)[..., None]
    vx = np.asarray(axial_speed_m_s, dtype=float)[..., None]
    rho = np.asarray(density_kg_m3, dtype=float)[..., None]
    dt, dq = station_loads(phi, omega, vx, rho, rotor, geom)
    if not np.all(exists):
        dt_0, dq_0 = loads_without_induction(phi, omega, vx, rho, rotor, geom)
        dt, dq = np.where(exists, dt, dt_0), np.where(exists, dq, dq_0)
    thrust, torque = integrate_loads(dt, dq, geom)
    return RotorLoads(thrust, torque, torque * np.asarray(omega_rad_s, dtype=float), phi)
