"""Rotor loads in edgewise flow: the BEM of ``bem.py`` resolved over azimuth.

A rotor sees an axial velocity V_x (along its shaft, into the disk positive, as in ``bem.py``)
and an edgewise velocity V_e in the disk plane. Each annulus r has two unknowns, its
azimuth-mean axial velocity through the disk u_x = V_x + v (v the induced velocity) and its
swirl u_θ, and two balances, each a blade-element load averaged over the azimuth ψ against
the momentum of the annulus's mass flow (Glauert's forward-flight momentum, annulus by
annulus, with the Prandtl factor F):

    B/2 c ⟨W² C_x⟩_ψ     = 4π r F v U            (thrust)
    B/2 c r ⟨W² C_θ⟩_ψ   = 2π r² F u_θ U         (torque)
    U = √(V_e² + u_x²)   (the mass-flow speed; U = u_x in axial flow)

At azimuth ψ (0 downstream, 90° advancing) a blade element sees
    U_T = Ω_a r + V_e sin ψ − u_θ/2,   U_P = V_x + v (1 + k_x (r/R) cos ψ + k_y (r/R) sin ψ),
    W² = U_T² + U_P²,  φ_ψ = atan2(U_P, U_T),  α = θ_twist − φ_ψ,
with Drees's quasi-steady first-harmonic inflow (Leishman, Principles of Helicopter
Aerodynamics, 2nd ed., eq 10.18): k_x = 4/3 (1 − cos χ − 1.8 μ²)/sin χ, k_y = −2μ, the wake skew
χ = atan2(V_e, u_x), μ = V_e/(Ω_a R), evaluated at min(μ, 0.4), the range Drees fitted. The
radial component V_e cos ψ is left out (no radial flow, as in Glauert's blade element).

In axial flow (V_e = 0) every azimuth is the same, U = u_x, k_x = k_y = 0, and the two
balances are those the Ruh–Hwang residual of ``bem.py`` (eq 14) combines into one: the
solution is the axial BEM's, which is also where the solve starts (it then takes no step:
``test_edgewise.py`` checks 1e-9). Beyond, the annulus unknowns are continued in V_e from
there by damped Newton steps in the edgewise angle atan(V_e/√(V_x² + (Ω_a R)²)).

Outputs: thrust T = ∫ B/2 ρ c ⟨W² C_x⟩ dr, torque Q = ∫ B/2 ρ c r ⟨W² C_θ⟩ dr, P = QΩ, the
in-plane H-force H = ∫ B/2 ρ c ⟨W² C_θ sin ψ⟩ dr (positive along the edgewise stream: the
rotor's drag), and the disk-mean induced velocity ∫ v 2πr dr/(πR²).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .backend import NUMPY
from .bem import (Rotor, _section_state, aerodynamic_speed_rad_s, inflow_angle_and_momentum, prandtl_loss_factor,
                  station_geometry)

AZIMUTH_POINTS = 24          # uniform in ψ: the periodic trapezoid is exact for harmonics below 24
DREES_MU_MAX = 0.4           # Drees's inflow coefficients are held beyond this advance ratio
CONTINUATION_STEP_RAD = 0.025  # the edgewise angle atan(V_e/√(V_x² + (Ω_a R)²)) is reached in these steps
NEWTON_ITERATIONS = 40       # per continuation step (most take 3–6)
NEWTON_TOLERANCE = 1e-10     # on the balances, relative to their scale
BACKTRACKS = 4               # step halvings per Newton step
WARM_START_MIN_ANGLE_RAD = 0.2  # below it every solve continues from the axial solution (8 steps at most)
PLATE_JOIN_ANGLE_RAD = 0.5   # beyond it the axial BEM's stalled plates join the balances (``_joined``)
INFLOW_MODELS = ("drees", "uniform")


@dataclass(frozen=True)
class EdgewiseLoads:
    thrust_n: np.ndarray
    torque_nm: np.ndarray
    power_w: np.ndarray
    h_force_n: np.ndarray                 # in-plane, along the edgewise stream
    induced_velocity_m_s: np.ndarray      # disk-mean v
    converged: np.ndarray                 # every annulus's balances met (to 1e-10 of its scale)
    inflow: tuple = None                  # (v, u_θ) per station: a warm start for the next solve


def azimuths_rad(count=AZIMUTH_POINTS):
    return 2.0 * np.pi * np.arange(count) / count


def drees_coefficients(edgewise_m_s, axial_flow_m_s, tip_speed_m_s, ops=NUMPY):
    """(k_x, k_y) of Drees's linear inflow, the wake skew χ = atan(|V_e|/|u_x|) ∈ [0, π/2], with
    1 − cos χ over sin χ written as tan(χ/2) and
    1.8μ²/sin χ as 1.8μ·U/(Ω_a R), so both are 0, not 0/0, in axial flow."""
    along = ops.fabs(edgewise_m_s)
    mu = ops.fmin(along / tip_speed_m_s, DREES_MU_MAX)
    chi = ops.arctan2(along, ops.fabs(axial_flow_m_s))   # flow from either side of the disk
    flow = ops.hypot(edgewise_m_s, axial_flow_m_s)
    over_sin = ops.where(along > 0, mu * flow / ops.fmax(along, 1e-300), 0.0)
    k_x = 4.0 / 3.0 * (ops.tan(0.5 * chi) - 1.8 * mu * over_sin)
    # ψ = 0 downstream and 90° advancing, for either direction
    side = ops.where(edgewise_m_s > 0, 1.0, ops.where(edgewise_m_s < 0, -1.0, 0.0))
    return side * k_x, -2.0 * side * mu


def element_flow(s, c, axial, v, u_theta, vt, edgewise, k_x, k_y, x, branch, twist, ops=NUMPY):
    """(W², φ_ψ, α) of the blade elements at the azimuth (sin ψ, cos ψ) = (s, c): the module
    docstring's U_T, U_P from ``station_terms``, φ_ψ = atan2(U_P, U_T) + branch."""
    u_p = axial + v * (1.0 + (k_x * c + k_y * s) * x)
    u_t = vt + edgewise * s - 0.5 * u_theta
    phi = ops.arctan2(u_p, u_t) + branch
    # where the retreating blade sees reverse flow (U_T < 0), φ_ψ passes ±π as U_P changes sign:
    # α is wrapped into [−π, π) there so that the (periodic) polar sees one continuous angle
    alpha = twist - phi
    alpha = ops.where(ops.fabs(alpha) > ops.pi, ops.mod(alpha + ops.pi, 2.0 * ops.pi) - ops.pi, alpha)
    return u_p**2 + u_t**2, phi, alpha


def blade_element(s, c, *terms, airfoil, ops=NUMPY):
    """(W² C_x, W² C_θ, W² C_θ sin ψ) of the blade elements at the azimuth (s, c) = (sin ψ, cos ψ)
    (``element_flow``'s arguments)."""
    w2, phi, alpha = element_flow(s, c, *terms, ops=ops)
    cl, cd = airfoil.coefficients(alpha, ops)
    c_x = cl * ops.cos(phi) - cd * ops.sin(phi)
    c_theta = cl * ops.sin(phi) + cd * ops.cos(phi)
    return w2 * c_x, w2 * c_theta, w2 * c_theta * s


def azimuth_means(terms, psi, airfoil, ops):
    """⟨blade_element⟩ over the uniform azimuths ψ (the periodic trapezoid). numpy: ψ along a
    new axis before the stations; CasADi: a sum over ψ (the simulator's kernel takes every
    element at once instead, model/symbolic.py)."""
    if ops.name == "numpy":
        s, c = np.sin(psi)[:, None], np.cos(psi)[:, None]
        out = blade_element(s, c, *(np.asarray(a)[..., None, :] for a in terms), airfoil=airfoil, ops=ops)
        return tuple(np.mean(t, axis=-2) for t in out)
    sums = None
    for angle in psi:
        out = blade_element(float(np.sin(angle)), float(np.cos(angle)), *terms, airfoil=airfoil, ops=ops)
        sums = out if sums is None else tuple(a + b for a, b in zip(sums, out))
    return tuple(t / len(psi) for t in sums)


def station_terms(v, u_theta, omega, axial, edgewise, geom, inflow="drees", ops=NUMPY):
    """(``element_flow``'s station arguments, φ̄ the mean flow angle, u_x) per station."""
    aero = aerodynamic_speed_rad_s(omega, ops)
    tip_speed, vt = aero * geom.radius, aero * geom.r
    u_x = axial + v
    k_x, k_y = drees_coefficients(edgewise, u_x, tip_speed, ops) if inflow == "drees" else (0.0 * v, 0.0 * v)
    x = geom.r / geom.radius
    # the azimuth's flow angle on the branch of the mean one, φ̄ ∈ (−π/2, π/2] as bem.py's φ:
    # atan2 itself wherever the mean tangential flow is forward (all but stopped rotors)
    mean_t = vt - 0.5 * u_theta
    mean_phi = ops.arctan(u_x / ops.where(mean_t == 0, 1e-300, mean_t))
    branch = mean_phi - ops.arctan2(u_x, mean_t)
    return (axial, v, u_theta, vt, edgewise, k_x, k_y, x, branch, geom.twist), mean_phi, u_x


def annulus_balances(v, u_theta, omega, axial, edgewise, rotor: Rotor, geom, psi, inflow="drees", ops=NUMPY,
                     means=azimuth_means):
    """(thrust balance, torque balance) per station, units N/m/ρ and N·m/m/ρ, and the pieces
    the loads need (the module docstring's balances). numpy: stations along the last axis,
    ``omega``, ``axial``, ``edgewise`` with a trailing axis of 1; CasADi: station columns
    and scalars. ``means``: how the azimuth mean is taken (``azimuth_means``'s signature)."""
    terms, mean_phi, u_x = station_terms(v, u_theta, omega, axial, edgewise, geom, inflow, ops)
    thrust_w2, torque_w2, h_w2 = means(terms, psi, rotor.airfoil, ops)
    loss = prandtl_loss_factor(mean_phi, geom, rotor.tip_loss, rotor.hub_loss, ops)
    flow = ops.hypot(edgewise, u_x)
    half_bc = 0.5 * geom.blades * geom.chord
    thrust_be, torque_be, h_be = half_bc * thrust_w2, half_bc * geom.r * torque_w2, half_bc * h_w2
    f_thrust = thrust_be - 4.0 * ops.pi * geom.r * loss * v * flow
    f_torque = torque_be - 2.0 * ops.pi * geom.r**2 * loss * u_theta * flow
    return f_thrust, f_torque, (thrust_be, torque_be, h_be)


def annulus_apparent_mass_m2(geom):
    """Apparent mass per unit radius over ρ of each annulus, m'/ρ = (16/3) R r in m²: the
    apparent mass of a disk accelerating normal to itself, (8/3) ρ R³ (Lamb; the uniform mode of
    Pitt & Peters's dynamic inflow, 1981; Leishman ch. 10), spread over the disk by area,
    8ρR/(3π) per unit area. Over a disk without hub, ∫ m' dr = (8/3) ρ R³."""
    return 16.0 / 3.0 * geom.radius * geom.r


def inflow_rates(f_thrust, f_torque, geom):
    """(dv/dt, du_θ/dt) per annulus of the dynamic inflow: each annulus's air accelerated by
    its unbalanced loads (``annulus_balances``), m' v̇ = f_thrust and m' r u̇_θ = f_torque, with
    the same apparent mass m' (``annulus_apparent_mass_m2``) for the swirl. The equilibrium
    (f = 0) is the quasi-steady solution, and near it both balances fall with their own unknown
    (more inflow, more momentum and less blade thrust), so the lag is stable. The momentum
    term alone gives the axial inflow the time constant (2/(3π)) R/(F v) in hover and
    (4/(3π)) R/(F U) in fast flow (U ≫ v)."""
    mass = annulus_apparent_mass_m2(geom)
    return f_thrust / mass, f_torque / (mass * geom.r)


def _axial_start(rotor, geom, omega, axial):
    """(v, u_θ, momentum) of the axial BEM's canonical solution (bem.py, eqs 14–16) per
    station; where momentum theory has no solution there (a stopped rotor in deep descent)
    v = u_θ = 0: the blade elements alone, as ``bem.rotor_loads`` has them."""
    phi, exists = inflow_angle_and_momentum(omega, axial, rotor, geom)
    om, vx = omega[..., None], axial[..., None]
    vt, sigma, _c_x, c_theta, loss = _section_state(phi, om, vx, rotor, geom, NUMPY)
    denominator = 4.0 * loss * np.sin(phi) * np.cos(phi) + sigma * c_theta
    u_x = 4.0 * loss * vt * np.sin(phi) ** 2 / denominator
    u_theta = 2.0 * sigma * c_theta * vt / denominator
    return np.where(exists, u_x - vx, 0.0), np.where(exists, u_theta, 0.0), exists


def _joined(momentum, edgewise, angle):
    """The stations whose balances are solved at edgewise angle ``angle``: in edgewise flow
    those with an axial momentum solution, and beyond PLATE_JOIN_ANGLE_RAD also the axial
    BEM's stalled plates (a stopped or slow rotor in deep descent, ``_axial_start``): there
    Glauert's mass flow U ≥ |V_e| gives their annuli a balance, which the lift rotors idled
    in cruise reach, and a station's switch between plate and solution in the axial BEM (at
    one ψ) would otherwise step the loads at every χ."""
    return (edgewise != 0) & (momentum | (np.abs(angle) >= PLATE_JOIN_ANGLE_RAD))


def _as_plates(plate, v, u_theta, met):
    """Plate stations whose balances Newton did not meet stay plates (v = u_θ = 0, met):
    the blade elements alone, as ``bem.rotor_loads`` has them. → (v, u_θ, met)."""
    back = plate & ~met
    return np.where(back, 0.0, v), np.where(back, 0.0, u_theta), met | back


def _newton(v, u_theta, solving, om, vx, ve, rotor, geom, psi, inflow, scale, iterations=NEWTON_ITERATIONS):
    """Newton on both balances of every station in ``solving`` (a forward-difference Jacobian,
    2 × 2 per station), each step backtracked until it lowers that station's |f|² (halved up to
    BACKTRACKS times, then taken as it is): inboard annuli whose solution moves far with V_e
    otherwise cycle. → (v, u_θ, balances met)."""
    f1, f2, _ = annulus_balances(v, u_theta, om, vx, ve, rotor, geom, psi, inflow)
    met = ~solving
    for _ in range(iterations):
        met = ~solving | (np.maximum(np.abs(f1), np.abs(f2)) / scale < NEWTON_TOLERANCE)
        if np.all(met):
            break
        h_v, h_t = 1e-6 * (np.abs(v) + 1.0), 1e-6 * (np.abs(u_theta) + 1.0)
        g1, g2, _ = annulus_balances(v + h_v, u_theta, om, vx, ve, rotor, geom, psi, inflow)
        e1, e2, _ = annulus_balances(v, u_theta + h_t, om, vx, ve, rotor, geom, psi, inflow)
        a, b, c, d = (g1 - f1) / h_v, (e1 - f1) / h_t, (g2 - f2) / h_v, (e2 - f2) / h_t
        det = a * d - b * c
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        with np.errstate(over="ignore", invalid="ignore"):
            dv, dt = -(d * f1 - b * f2) / det, -(a * f2 - c * f1) / det
        # no step longer than half the section's speed scale
        step = np.hypot(dv, dt)
        lam = np.where(np.isfinite(step), np.minimum(1.0, 0.5 * np.sqrt(scale / geom.chord) / np.maximum(step, 1e-300)), 0.0)
        dv, dt = np.nan_to_num(dv), np.nan_to_num(dt)
        merit = f1**2 + f2**2
        pending = ~met
        for k in range(BACKTRACKS + 1):
            v_try, t_try = np.where(pending, v + lam * dv, v), np.where(pending, u_theta + lam * dt, u_theta)
            t1, t2, _ = annulus_balances(v_try, t_try, om, vx, ve, rotor, geom, psi, inflow)
            take = pending & ((t1**2 + t2**2 < merit) | (k == BACKTRACKS))
            v, u_theta = np.where(take, v_try, v), np.where(take, t_try, u_theta)
            f1, f2 = np.where(take, t1, f1), np.where(take, t2, f2)
            pending = pending & ~take
            if not np.any(pending):
                break
            lam = 0.5 * lam
    return v, u_theta, met


def edgewise_rotor_loads(rotor: Rotor, omega_rad_s, axial_speed_m_s, edgewise_speed_m_s, density_kg_m3,
                         radius_m=None, azimuth_points=AZIMUTH_POINTS, inflow="drees", start=None) -> EdgewiseLoads:
    """Loads of one rotor at rotor speed Ω, axial speed V_x and edgewise speed V_e (the module
    docstring's model); the inputs broadcast against each other. ``inflow``: "drees" (the
    first-harmonic distribution over the disk) or "uniform" (each annulus's v the same at
    every azimuth: Glauert's momentum theory, annulus by annulus). ``start``: (v, u_θ) per
    station of a nearby solution (``EdgewiseLoads.inflow``, e.g. the previous time step's),
    from which Newton starts directly; where it does not converge from there, the solve
    continues from the axial solution as without it."""
    if inflow not in INFLOW_MODELS:
        raise ValueError(f"field 'inflow' = {inflow!r} must be one of {list(INFLOW_MODELS)}")
    omega, axial, edgewise, rho = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in
                                                        (omega_rad_s, axial_speed_m_s, edgewise_speed_m_s,
                                                         density_kg_m3)))
    geom = station_geometry(rotor, radius_m)
    psi = azimuths_rad(azimuth_points)
    v, u_theta, momentum = _axial_start(rotor, geom, omega, axial)
    tip_speed = aerodynamic_speed_rad_s(omega) * geom.radius
    om, vx, ve = omega[..., None], axial[..., None], edgewise[..., None]
    scale = (tip_speed[..., None] ** 2 + vx**2 + ve**2) * geom.chord
    base = np.hypot(vx, tip_speed[..., None])
    angle = np.arctan2(ve, base)
    plate = ~momentum
    # in axial flow the axial solution is the answer as it stands (exactly bem.rotor_loads)
    solving = _joined(momentum, ve, angle)
    met = ~solving
    # near axial flow a stalled annulus can have several solutions, and the one continued in time
    # need not be the one continued from the axial solution (the maps' table): the warm start is
    # taken only beyond WARM_START_MIN_ANGLE_RAD, where the continuation would take many steps
    warm = solving & (np.abs(angle) >= WARM_START_MIN_ANGLE_RAD)
    if start is not None and np.any(warm):
        v0, t0 = (np.broadcast_to(a, np.shape(v)) for a in start)
        v_w, t_w, met_w = _as_plates(plate, *_newton(np.where(warm, v0, v), np.where(warm, t0, u_theta), warm,
                                                     om, vx, ve, rotor, geom, psi, inflow, scale))
        done = np.all(met_w, axis=-1, keepdims=True) & warm  # a point is warm-solved when all its stations are
        v, u_theta = np.where(done, v_w, v), np.where(done, t_w, u_theta)
        solving = solving & ~done
        met = met | done
    if np.any(solving):
        # continuation in the edgewise angle, so a stopped rotor's μ → ∞ is a bounded march
        steps = int(max(1, np.ceil(np.max(np.where(solving, np.abs(angle), 0.0)) / CONTINUATION_STEP_RAD)))
        for k in range(1, steps + 1):
            target = ve if k == steps else base * np.tan(angle * (k / steps))
            active = solving & _joined(momentum, ve, angle * (k / steps))
            v, u_theta, met_c = _as_plates(plate, *_newton(v, u_theta, active, om, vx, target, rotor, geom, psi,
                                                           inflow, scale))
        met = met | met_c
    return _loads(v, u_theta, omega, vx, ve, rho, rotor, geom, psi, inflow, np.all(met, axis=-1))


def _loads(v, u_theta, omega, vx, ve, rho, rotor, geom, psi, inflow, converged) -> EdgewiseLoads:
    """The module docstring's outputs from the annulus unknowns (v, u_θ)."""
    _, _, (thrust_be, torque_be, h_be) = annulus_balances(v, u_theta, omega[..., None], vx, ve, rotor, geom, psi, inflow)
    w = geom.weight
    thrust = rho * np.sum(thrust_be * w, axis=-1)
    torque = rho * np.sum(torque_be * w, axis=-1)
    induced = np.sum(v * 2.0 * np.pi * geom.r * w, axis=-1) / (np.pi * geom.radius**2)
    return EdgewiseLoads(thrust_n=thrust, torque_nm=torque, power_w=torque * omega,
                         h_force_n=rho * np.sum(h_be * w, axis=-1), induced_velocity_m_s=induced,
                         converged=converged, inflow=(v, u_theta))


def edgewise_loads_march(rotor: Rotor, omega_rad_s, axial_speed_m_s, edgewise_columns_m_s, radius_m=None,
                         substeps=2, iterations=12, progress=None):
    """Loads at ρ = 1 along a march in V_e: the points (Ω, V_x) (1-D arrays) at each edgewise
    speed of ``edgewise_columns_m_s`` (columns × points, the first column 0: the axial BEM),
    every column solved by Newton from the previous one's inflow through ``substeps`` equal
    steps, at most ``iterations`` each (the continuation of ``edgewise_rotor_loads`` shared
    by a whole table, rotor_map_2d.py). A point whose balances are not met in a column
    restarts the next one from its last converged inflow. ``progress(done, columns)`` is
    called after each column. → EdgewiseLoads per column."""
    omega = np.asarray(omega_rad_s, dtype=float)
    axial = np.asarray(axial_speed_m_s, dtype=float)
    columns = np.asarray(edgewise_columns_m_s, dtype=float)
    geom = station_geometry(rotor, radius_m)
    psi = azimuths_rad()
    v, u_theta, momentum = _axial_start(rotor, geom, omega, axial)
    tip_speed = aerodynamic_speed_rad_s(omega) * geom.radius
    om, vx = omega[..., None], axial[..., None]
    base, plate = np.hypot(vx, tip_speed[..., None]), ~momentum
    good_v, good_t = v.copy(), u_theta.copy()
    out, previous = [], np.zeros_like(omega)
    for column in columns:
        ve = column[..., None]
        scale = (tip_speed[..., None] ** 2 + vx**2 + ve**2) * geom.chord
        for k in range(1, substeps + 1):
            target = previous[..., None] + (ve - previous[..., None]) * (k / substeps)
            active = _joined(momentum, target, np.arctan2(target, base))
            v, u_theta, met = _as_plates(plate, *_newton(v, u_theta, active, om, vx, target, rotor, geom, psi,
                                                         "drees", scale, iterations))
        ok = np.all(met, axis=-1, keepdims=True)
        good_v, good_t = np.where(ok, v, good_v), np.where(ok, u_theta, good_t)
        v, u_theta = good_v.copy(), good_t.copy()
        out.append(_loads(v, u_theta, omega, vx, ve, 1.0, rotor, geom, psi, "drees", ok[..., 0]))
        previous = column
        if progress is not None:
            progress(len(out), len(columns))
    return out
