"""Blade quadrature: loads over [hub_radius_m, radius_m] with zero-load ends at the hub and tip
radii themselves (CCBlade's convention), every given station evaluated, and the cosine rule."""
import numpy as np
import pytest

from evtol_planner.model.bem import Rotor, cosine_stations, rotor_loads


def _blade(template: Rotor, r, integration):
    """The template's linear chord and twist (root → tip) at stations r."""
    return template.with_stations(r, integration)


def _hover(rotor, omega=100.0, axial_speed_m_s=0.0):
    loads = rotor_loads(rotor, omega, axial_speed_m_s, 1.2)
    return float(loads.thrust_n), float(loads.power_w)


def test_weights_by_hand():
    """Hub 0.2, tip 1, stations 0.4, 0.6, 0.8 (ends not given): trapezoid weights
    (r_{i+1} − r_{i−1})/2 = 0.2 each; with the tip station given, it is the end and the
    inner weights are unchanged. Cosine rule at r = 0.6 (θ = π/2, neighbours at 0.4 and 0.8,
    θ = acos(±0.5)): (2π/3 − π/3)/2 · 0.4 · 1 = π/15."""
    polar = type("P", (), {"coefficients": lambda self, a, ops: (a, 0 * a)})()
    short = Rotor(2, 1.0, 0.2, np.array([0.4, 0.6, 0.8]), np.full(3, 0.1), np.zeros(3), polar)
    np.testing.assert_allclose(short.normalized_stations()[3], [0.2, 0.2, 0.2], rtol=1e-12)
    full = Rotor(2, 1.0, 0.2, np.array([0.2, 0.4, 0.6, 0.8, 1.0]), np.full(5, 0.1), np.zeros(5), polar)
    assert full.num_evaluated == 3
    np.testing.assert_allclose(full.normalized_stations()[3], [0.2, 0.2, 0.2], rtol=1e-12)
    cos = Rotor(2, 1.0, 0.2, np.array([0.4, 0.6, 0.8]), np.full(3, 0.1), np.zeros(3), polar, integration="cosine")
    assert cos.normalized_stations()[3][1] == pytest.approx(np.pi / 15, rel=1e-12)
    # a load that falls like √ at both ends, f = √((r − R_hub)(R − r)), ∫ f dr = π(R − R_hub)²/8:
    # in θ it is (R − R_hub)²/4 · sin²θ, which the trapezoid on cosine stations integrates exactly
    r = cosine_stations(0.2, 1.0, 12)
    exact = np.pi * 0.8**2 / 8
    sums = {}
    for integration in ("trapezoid", "cosine"):
        rotor = Rotor(2, 1.0, 0.2, r, np.full(12, 0.1), np.zeros(12), polar, integration=integration)
        r_eval, _, _, w = rotor.normalized_stations()
        sums[integration] = float(np.sum(np.sqrt((r_eval - 0.2) * (1.0 - r_eval)) * w))
    assert sums["cosine"] == pytest.approx(exact, rel=1e-12)
    assert abs(sums["trapezoid"] / exact - 1) > 1e-3


def test_a_station_list_short_of_the_tip_and_one_that_includes_it_agree(default_aircraft):
    """A CCBlade-style hover rotor, 30 stations from 0.01 R inside the hub to 0.01 R inside the
    tip, against the same list with the hub and tip radii added: thrust and torque within 0.5 %
    (each list integrated over [R_hub, R]; measured: equal, as they evaluate the same stations)."""
    template = default_aircraft.lift_rotor
    hub, tip = template.hub_radius_m, template.radius_m
    inner = np.linspace(hub + 0.01 * tip, 0.99 * tip, 30)
    short = _hover(_blade(template, inner, "trapezoid"))
    full = _hover(_blade(template, np.concatenate([[hub], inner, [tip]]), "trapezoid"))
    assert _blade(template, inner, "trapezoid").num_evaluated == 30
    np.testing.assert_allclose(short, full, rtol=5e-3)
    # and both are within 2 % of the converged loads (the linear end segments)
    converged = _hover(_blade(template, cosine_stations(hub, tip, 400), "cosine"))
    np.testing.assert_allclose(short, converged, rtol=2e-2)


@pytest.mark.parametrize("which, omega, axial", [("lift_rotor", 100.0, 0.0), ("cruise_rotor", 150.0, 45.0)])
def test_the_default_sixteen_stations_are_within_half_a_percent_of_converged(default_aircraft, which, omega, axial):
    """The default config's 16 cosine-spaced stations with the cosine rule against 400, thrust
    and power within 0.5 %: the lift rotor in hover (measured −0.02 %, −0.08 %), the cruise
    rotor at 45 m/s (−0.01 %, −0.03 %). The trapezoid in r on 16 uniform stations, the paper
    code's layout, is 3.1–5.0 % low there, which is what the cosine rule is for."""
    rotor = getattr(default_aircraft, which)
    assert rotor.integration == "cosine" and len(rotor.r_m) == 16
    point = (omega, axial)
    converged = _hover(_blade(rotor, cosine_stations(rotor.hub_radius_m, rotor.radius_m, 400), "cosine"), *point)
    np.testing.assert_allclose(_hover(rotor, *point), converged, rtol=5e-3)
    uniform = _hover(_blade(rotor, np.linspace(rotor.hub_radius_m, rotor.radius_m, 16), "trapezoid"), *point)
    assert np.all(np.array(uniform) < 0.985 * np.array(converged))


def test_a_station_inside_the_hub_is_refused():
    from evtol_planner.config import ConfigError, rotor_from_dict

    data = {"blades": 2, "radius_m": 1.0, "hub_radius_m": 0.2, "r_m": [0.1, 0.5, 0.9], "chord_m": [0.1] * 3,
            "twist_deg": [10] * 3, "airfoil": {"type": "analytic", "lift_slope_per_rad": 6.0,
                                               "zero_lift_drag_coefficient": 0.01}}
    with pytest.raises(ConfigError, match=r"r_m.*hub_radius_m = 0.2"):
        rotor_from_dict(data, "rotor", None)
