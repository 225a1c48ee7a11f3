"""BEM against CCBlade.jl's exact propeller case, momentum theory and the shipped rotors."""

import numpy as np
import pytest

from helpers import GUAM_CONFIG, DATA

from evtol_planner.model.atmosphere import density_kg_m3
from evtol_planner.model.aircraft import hover_trim
from evtol_planner.model.airfoil import AnalyticPolar
from evtol_planner.model.bem import Rotor, rotor_loads


class CCBladePolar:
    """Cl = 6.2α, Cd = 0.008 − 0.003Cl + 0.01Cl² (CCBlade.jl test suite)."""

    def coefficients(self, alpha, ops):
        cl = 6.2 * alpha
        return cl, 0.008 - 0.003 * cl + 0.01 * cl * cl


@pytest.fixture(scope="module")
def ccblade_prop():
    radius = 0.8
    r = np.linspace(radius / 10, radius, 11)
    return Rotor(2, radius, 0.0, r, np.full(11, 0.10), np.arctan(1.0 / (2 * np.pi * r)), CCBladePolar(),
                 tip_loss=False, hub_loss=False, integration="rectangle")


# The reference is the aerodynamics4students spreadsheet converged to 1e-6 (CCBlade.jl tsim).
# Measured: 3.0e-7, 7.3e-7 and 1.03e-5 relative; the windmilling 40 m/s case sits just above
# 1e-5 (the reference's own convergence), hence its 2e-5 bound.
@pytest.mark.parametrize("speed, thrust, rel", [(1.0, 1045.361193032356, 1e-5), (20.0, 551.815917391907, 1e-5),
                                                (40.0, -213.169213043848, 2e-5)])
def test_ccblade_exact_thrust(ccblade_prop, speed, thrust, rel):
    loads = rotor_loads(ccblade_prop, 2100 * np.pi / 30, speed, 1.225)
    assert float(loads.thrust_n) == pytest.approx(thrust, rel=rel)


def test_ccblade_exact_coefficients(ccblade_prop):
    omega, speed, rho, d = 2100 * np.pi / 30, 20.0, 1.225, 1.6
    loads = rotor_loads(ccblade_prop, omega, speed, rho)
    n = omega / (2 * np.pi)
    ct = float(loads.thrust_n) / (rho * n**2 * d**4)
    cq = float(loads.torque_nm) / (rho * n**2 * d**5)
    eta = float(loads.thrust_n) * speed / float(loads.power_w)
    assert ct == pytest.approx(0.056110238632657, rel=1e-5)
    assert cq == pytest.approx(0.004337202960642, rel=1e-5)
    assert eta == pytest.approx(0.735350632777002, rel=1e-5)


@pytest.mark.parametrize("cfg", ["paper_aircraft", "default_aircraft"])
def test_hover_momentum_bound(cfg, request):
    """Ideal power T^1.5/sqrt(2ρA) ≤ BEM power: figure of merit < 1."""
    ac = request.getfixturevalue(cfg)
    rho = float(density_kg_m3(100.0))
    for omega in (60.0, 90.0, 120.0):
        loads = rotor_loads(ac.lift_rotor, omega, 0.0, rho)
        area = np.pi * ac.lift_rotor.radius_m**2
        ideal = float(loads.thrust_n) ** 1.5 / np.sqrt(2 * rho * area)
        assert 0.3 < ideal / float(loads.power_w) < 1.0


def test_prandtl_loss_factor_by_hand():
    """Station r = 1.44 m of R = 1.6 m (hub 0.32 m), B = 2, φ = 0.1 rad:
    f_tip = B/2 (R − r)/(r sin φ) = 0.16/(1.44 · 0.0998334) = 1.112965,
    F_tip = (2/π) acos(e^−1.112965) = 0.786858; f_hub = 1.12/(0.32 · 0.0998334) = 35.06, F_hub = 1."""
    from evtol_planner.model.bem import StationGeometry, prandtl_loss_factor
    geom = StationGeometry(r=1.44, chord=None, twist=None, weight=None, radius=1.6, hub_radius=0.32, blades=2)
    assert float(prandtl_loss_factor(0.1, geom, tip_loss=True, hub_loss=False)) == pytest.approx(0.786858, rel=1e-6)
    assert float(prandtl_loss_factor(0.1, geom, tip_loss=True, hub_loss=True)) == pytest.approx(0.786858, rel=1e-6)
    assert float(prandtl_loss_factor(0.1, geom, tip_loss=False, hub_loss=False)) == 1.0


def _leishman_hover(x, theta, sigma, blades, cd0, tip_loss=True, iterations=200):
    """Blade-element momentum theory in hover after Leishman (Principles of Helicopter
    Aerodynamics, 2nd ed., eqs 3.126, 3.131, 3.137): small angles, linear lift a = 2π, Prandtl tip
    loss, λ(r) = (σa/16F)(√(1 + 32Fθr/(σa)) − 1), F = (2/π) acos(e^−f), f = (B/2)(1 − r)/λ
    (F = 1 without tip loss), then C_T = ∫ 4Fλ²r dr, C_P = ∫ λ dC_T + ½σC_d0 r³ dr. An
    independent formulation of the same physics (ours solves the exact inflow-angle residual,
    without small angles)."""
    a = 2 * np.pi
    inner = x < 1.0 if tip_loss else np.ones_like(x, dtype=bool)
    F = np.ones(inner.sum())
    for _ in range(iterations if tip_loss else 1):
        lam = sigma * a / (16 * F) * (np.sqrt(1 + 32 * F * theta[inner] * x[inner] / (sigma * a)) - 1)
        if tip_loss:
            F = 2 / np.pi * np.arccos(np.exp(-0.5 * blades * (1 - x[inner]) / lam))
    if tip_loss:                                                 # F = 0 at the tip
        F, lam = np.append(F, 0.0), np.append(lam, 0.0)
    d_ct = 4 * F * lam**2 * x
    d_cp = lam * d_ct + 0.5 * sigma * cd0 * x**3
    return np.trapezoid(d_ct, x), np.trapezoid(d_cp, x)


def test_hover_against_leishman_bemt():
    """A helicopter-like rotor (R 5 m, 4 blades, chord 0.35 m: σ = 0.089, twist 12° → 4°,
    C_l = 2πα, C_d = 0.01) at 40 rad/s: our BEM's thrust, power and figure of merit against
    Leishman's BEMT within 2 % (measured −1.4 %, −1.2 %; the small-angle forms account for it),
    and what the tip loss takes (1.7 % of the thrust, 0.6 % of the power here) within 0.5 % of
    what it takes in Leishman's (1.9 %, 0.7 %: the small-angle error nearly cancels in the ratio)."""
    R, B, chord, rho, omega = 5.0, 4, 0.35, 1.225, 40.0
    x = np.linspace(0.1, 1.0, 401)
    theta = np.radians(12.0 - 8.0 * x)
    area, tip_speed, sigma = np.pi * R**2, omega * R, B * chord / (np.pi * R)
    ours, ref = {}, {}
    for tip_loss in (True, False):
        rotor = Rotor(B, R, 0.1 * R, x * R, np.full_like(x, chord), theta, AnalyticPolar(0.0, 2 * np.pi, 0.01, 0.0, 0.0),
                      tip_loss=tip_loss, hub_loss=False, integration="trapezoid")
        loads = rotor_loads(rotor, omega, 0.0, rho)
        ours[tip_loss] = (float(loads.thrust_n) / (rho * area * tip_speed**2),
                          float(loads.power_w) / (rho * area * tip_speed**3))
        ref[tip_loss] = _leishman_hover(x, theta, sigma, B, 0.01, tip_loss=tip_loss)
    (ct, cp), (ct_ref, cp_ref) = ours[True], ref[True]
    print(f"CT {ct:.6f} vs {ct_ref:.6f}, CP {cp:.7f} vs {cp_ref:.7f}")
    assert ct == pytest.approx(ct_ref, rel=0.02)
    assert cp == pytest.approx(cp_ref, rel=0.02)
    figure_of_merit = lambda ct_, cp_: ct_**1.5 / np.sqrt(2) / cp_
    assert figure_of_merit(ct, cp) == pytest.approx(figure_of_merit(ct_ref, cp_ref), rel=0.02)
    for i in (0, 1):                                             # thrust, power: with / without tip loss
        assert ours[True][i] / ours[False][i] == pytest.approx(ref[True][i] / ref[False][i], rel=5e-3)


def test_hover_trim_of_shipped_aircraft(paper_aircraft, default_aircraft):
    """Pinned (docs/model.md): default 101.98 rad/s and 87.31 kW per lift rotor, paper-code
    72.16 rad/s and 105.67 kW (just above its stated 103,652 W limit), to 0.2 %."""
    weight_per_rotor = 3724 * 9.81 / 8
    omega, thrust, power = hover_trim(default_aircraft)
    assert thrust == pytest.approx(weight_per_rotor, rel=1e-6)
    assert power == pytest.approx(87_306.0, rel=2e-3) and omega == pytest.approx(101.98, rel=2e-3)
    omega_paper, _, power_paper = hover_trim(paper_aircraft)
    assert power_paper == pytest.approx(105_669.0, rel=2e-3) and omega_paper == pytest.approx(72.16, rel=2e-3)


def test_bracketed_solve_zeroes_residual(default_aircraft):
    from evtol_planner.model.bem import inflow_residual, solve_inflow_angle, station_geometry
    rotor = default_aircraft.cruise_rotor
    geom = station_geometry(rotor)
    for omega, vx in [(0.0, 0.1), (1.0, 40.0), (50.0, 0.0), (150.0, 60.0), (100.0, -3.0)]:
        phi = solve_inflow_angle(omega, vx, rotor, geom)
        args = (np.array(omega)[..., None], np.array(vx)[..., None], rotor, geom)
        res = inflow_residual(phi, *args)
        assert np.all(np.isfinite(phi))
        # a root: the residual is ~0, or changes sign within 1e-9 rad (steep where the
        # table polar stalls, so |R| alone can stay ~1e-4 at a converged φ)
        small = np.abs(res) < 1e-6 * (omega * rotor.radius_m + abs(vx) + 1)
        crossing = np.sign(inflow_residual(phi - 1e-9, *args)) * np.sign(inflow_residual(phi + 1e-9, *args)) <= 0
        assert np.all(small | crossing)


@pytest.mark.parametrize("which", ["lift", "cruise"])
def test_every_station_lands_on_its_root_to_the_tolerance(which, default_aircraft, paper_aircraft):
    """Over Ω 5–250 rad/s × V_x −5…50 m/s on three aircraft, every station with a root has, at the
    solved φ, a residual within the bracket tolerance (1e-11 rad) times R's slope: |R| ≤ 1e-10 (Ωr + |V_x|
    + 1) (measured ≤ 3e-11). A station whose residual reached zero while others iterated on must
    stay there: a bisection step from an exact root loses the bracket (letting it iterate on, the
    solve ends up to 6e-9 off)."""
    from evtol_planner.config import load_aircraft
    from evtol_planner.model.bem import inflow_angle_and_momentum, inflow_residual, station_geometry
    guam = load_aircraft(GUAM_CONFIG)
    omega, vx = (g.ravel() for g in np.meshgrid(np.linspace(5.0, 250.0, 25), np.linspace(-5.0, 50.0, 23)))
    for ac in (default_aircraft, paper_aircraft, guam):
        rotor = ac.lift_rotor if which == "lift" else ac.cruise_rotor
        geom = station_geometry(rotor)
        phi, exists = inflow_angle_and_momentum(omega, vx, rotor, geom)
        res = inflow_residual(phi, omega[:, None], vx[:, None], rotor, geom)
        scale = omega[:, None] * geom.r + np.abs(vx[:, None]) + 1.0
        assert np.mean(exists) > 0.99                  # no root: a slow rotor in descent (stalled plates)
        assert np.max(np.abs(np.where(exists, res, 0.0)) / scale) <= 1e-10, ac.name


def _apc_10x5(resample_stations=None):
    """APC Thin Electric 10×5 as transcribed (tests/data/apc10x5), optionally resampled."""

    import yaml

    from evtol_planner.config import rotor_from_dict
    data_dir = DATA / "apc10x5"
    data = yaml.safe_load((data_dir / "apc_10x5.yaml").read_text())
    if resample_stations:
        data["resample_stations"] = resample_stations
    exp = np.loadtxt(data_dir / "uiuc_apce_10x5_5400rpm.csv")
    return rotor_from_dict(data, "apc_10x5.yaml", data_dir), exp[(exp[:, 0] >= 0.1) & (exp[:, 0] <= 0.55)]


def _apc_coefficients(rotor, advance_ratio):
    omega = 5400 * np.pi / 30
    n, d, rho = omega / (2 * np.pi), 2 * rotor.radius_m, 1.225
    loads = rotor_loads(rotor, np.full(len(advance_ratio), omega), advance_ratio * n * d, rho)
    return loads.thrust_n / (rho * n**2 * d**4), loads.power_w / (rho * n**3 * d**5)


@pytest.mark.parametrize("resample, ct_band, cp_band", [(None, (-0.065, 0.075), (-0.10, 0.012)),
                                                        (240, (-0.05, 0.095), (-0.082, 0.034))])
def test_apc_10x5_against_uiuc_wind_tunnel(resample, ct_band, cp_band):
    """APC Thin Electric 10×5 at 5400 rpm (geometry, NACA 4412 polar and UIUC data as in
    CCBlade.jl's tutorial, shipped in tests/data/apc10x5): CT and CP within ±10 % of the
    wind-tunnel values for J in 0.1–0.55, on the 18 measured stations as given (integrated
    from the hub radius 0.1 R, the first station 0.15 R evaluated, the last one the tip) and
    with the loads converged (240 stations, chord and twist linear between the measured
    ones). Measured: 18 stations CT −6.2…+7.2 %, CP −9.9…+0.9 %; 240: CT −4.6…+9.1 %,
    CP −7.9…+3.1 %; each band below is those ±0.3 %."""
    rotor, exp = _apc_10x5(resample_stations=resample)
    ct, cp = _apc_coefficients(rotor, exp[:, 0])
    err_ct, err_cp = ct / exp[:, 1] - 1, cp / exp[:, 2] - 1
    print("J", exp[:, 0], "\nCT err", np.round(err_ct, 3), "\nCP err", np.round(err_cp, 3))
    assert np.all(np.abs(err_ct) <= 0.10) and np.all(np.abs(err_cp) <= 0.10), (err_ct, err_cp)
    assert ct_band[0] <= err_ct.min() and err_ct.max() <= ct_band[1], err_ct
    assert cp_band[0] <= err_cp.min() and err_cp.max() <= cp_band[1], err_cp
    assert np.mean(np.abs(err_cp)) < 0.05 and np.mean(np.abs(err_ct)) < 0.05


def test_apc_10x5_loads_converge_in_the_station_count():
    """The trapezoid in r with zero load at the tip under-integrates the tip segment of the 18
    measured stations (0.05 R apart): CP there is 1.5–2.6 % below the converged value.
    Resampling converges: 240 → 480 stations changes CT and CP by < 0.1 %."""
    rotor18, exp = _apc_10x5()
    j = exp[:, 0]
    ct18, cp18 = _apc_coefficients(rotor18, j)
    ct240, cp240 = _apc_coefficients(_apc_10x5(240)[0], j)
    ct480, cp480 = _apc_coefficients(_apc_10x5(480)[0], j)
    assert np.max(np.abs(ct480 / ct240 - 1)) < 1e-3 and np.max(np.abs(cp480 / cp240 - 1)) < 1e-3
    assert np.max(np.abs(cp18 / cp480 - 1)) > 0.01
    assert np.all(cp18 < cp480)  # the linear tip segment always loses load


def test_resampled_stations_keep_the_given_geometry():
    """resample_stations: chord and twist are linear between the given stations, the ends kept."""
    rotor18, _ = _apc_10x5()
    rotor, _ = _apc_10x5(resample_stations=35)  # every given station lies on this grid (17 gaps × 2 + 1)
    assert len(rotor.r_m) == 35 and rotor.r_m[0] == rotor18.r_m[0] and rotor.r_m[-1] == rotor18.r_m[-1]
    np.testing.assert_allclose(rotor.chord_m[::2], rotor18.chord_m, rtol=1e-12)
    np.testing.assert_allclose(rotor.twist_rad[1::2], 0.5 * (rotor18.twist_rad[:-1] + rotor18.twist_rad[1:]), rtol=1e-12)


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(omega=st.floats(0.0, 400.0), axial=st.floats(-15.0, 80.0), which=st.sampled_from(["lift", "cruise"]),
       cfg=st.sampled_from(["default", "paper"]))
def test_bem_converges_in_its_bracket_over_the_envelope(paper_aircraft, default_aircraft, omega, axial, which, cfg):
    """For any rotor speed 0–400 rad/s and axial inflow −15…80 m/s (descent to beyond cruise),
    on both shipped aircraft: φ lies in the bracket (−π/2, π/2) and is a root of R (sign change
    or |R| at rounding level) wherever momentum theory has a solution, and thrust, torque, power
    are finite. When a root exists on (0, π/2) it is the smallest one (canonical). A stopped or
    barely turning rotor in descent has inboard stations with no root at all (found by this
    test): there φ is the flow angle without induction."""
    from evtol_planner.model.bem import (PHI_EPS, geometric_inflow_angle, inflow_residual, momentum_solution_exists,
                                         propeller_root_cells, solve_inflow_angle, station_geometry)
    ac = default_aircraft if cfg == "default" else paper_aircraft
    rotor = ac.lift_rotor if which == "lift" else ac.cruise_rotor
    geom = station_geometry(rotor)
    phi = solve_inflow_angle(omega, axial, rotor, geom)
    assert np.all(np.abs(phi) < 0.5 * np.pi)
    r = lambda x: inflow_residual(x, omega, axial, rotor, geom)
    scale = omega * geom.r + abs(axial) + 1.0
    at_root = (np.abs(r(phi)) <= 1e-8 * scale) | (np.sign(r(phi - 1e-9)) * np.sign(r(phi + 1e-9)) <= 0)
    exists = momentum_solution_exists(omega, axial, rotor, geom)
    assert np.all(at_root | ~exists)
    assert np.all(exists | (np.isclose(phi, geometric_inflow_angle(omega, axial, geom)) & (axial < 0)))
    lo, hi, found, _ = propeller_root_cells(omega, axial, rotor, geom)
    assert np.all(~found | ((phi >= lo - 1e-12) & (phi <= hi + 1e-12)))
    loads = rotor_loads(rotor, omega, axial, float(density_kg_m3(100.0)))
    assert np.isfinite(loads.thrust_n) and np.isfinite(loads.torque_nm) and np.isfinite(loads.power_w)
    assert PHI_EPS > 0


def test_stopped_rotor_in_deep_descent_acts_as_stalled_plates(default_aircraft):
    """A stopped lift rotor descending at 10 m/s (flow from below): the inboard stations have
    no momentum solution, and their loads are the blade elements' alone at the flow angle
    φ₀ = atan2(V_x, V_θ), computed here by hand from the polar: dT = ½ρ(V_x² + V_θ²) B c
    (C_l cos φ₀ − C_d sin φ₀). The rotor is pushed up (thrust > 0), like a plate in the
    upflow, and takes no shaft power (Ω = 0)."""
    from evtol_planner.model.backend import NUMPY
    from evtol_planner.model.bem import SPEED_FLOOR_RAD_S, momentum_solution_exists, station_geometry
    rotor, rho, vx = default_aircraft.lift_rotor, 1.2, -10.0
    geom = station_geometry(rotor)
    exists = momentum_solution_exists(0.0, vx, rotor, geom)
    assert 0 < np.count_nonzero(~exists) < len(exists)
    loads = rotor_loads(rotor, 0.0, vx, rho)
    vt = 0.5 * SPEED_FLOOR_RAD_S * geom.r          # the floored speed at Ω = 0
    phi0 = np.arctan2(vx, vt)
    cl, cd = rotor.airfoil.coefficients(geom.twist - phi0, NUMPY)
    by_hand = 0.5 * rho * (vx**2 + vt**2) * rotor.blades * geom.chord * (cl * np.cos(phi0) - cd * np.sin(phi0))
    assert np.allclose(loads.phi_rad[~exists], phi0[~exists])
    from evtol_planner.model.bem import station_loads
    dt_momentum, _ = station_loads(loads.phi_rad, 0.0, vx, rho, rotor, geom)
    expected = np.sum(np.where(exists, dt_momentum, by_hand) * geom.weight)
    assert loads.thrust_n == pytest.approx(expected, rel=1e-12)
    assert loads.thrust_n > 0 and loads.power_w == 0.0
