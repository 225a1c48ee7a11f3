"""Wind, gusts, Dryden turbulence and model mismatch in the simulated world (model/wind.py,
model/environment.py, evtol_planner/sim/disturbances.py)."""
import math

import numpy as np
import pytest

from evtol_planner.model.aircraft import evaluate_model, hover_trim
from evtol_planner.model.environment import Environment
from evtol_planner.model.wind import (DrydenTurbulence, body_wind_m_s, dryden_low_altitude_scales,
                                      one_minus_cosine_gust_m_s)
from evtol_planner.sim.disturbances import Disturbance, DisturbanceError
from evtol_planner.sim.simulator import Simulator


def test_body_wind_by_hand():
    # θ = 0.1 rad, a 5 m/s headwind and 2 m/s up: body x is (cos θ, sin θ), body z (sin θ, −cos θ)
    wxb, wzb = body_wind_m_s(-5.0, 2.0, 0.1)
    assert wxb == pytest.approx(-5 * 0.995004165 + 2 * 0.0998334166, abs=1e-8)   # −4.775351
    assert wzb == pytest.approx(-5 * 0.0998334166 - 2 * 0.995004165, abs=1e-8)   # −2.489175


def test_steady_wind_moves_the_forces_to_the_air_relative_velocity(default_aircraft):
    """In wind W the forces are those of still air at the air-relative velocity; only the
    kinematic terms of eqs 1, 2, 5, 6 see the inertial velocity: u̇ − q W_zb, ẇ + q W_xb,
    ẋ + W_x, ḣ + W_h."""
    ac = default_aircraft
    state = np.array([20.0, 1.0, 0.08, 0.05, 0.0, 100.0])
    speeds = np.array([80.0, 82.0, 150.0])
    wx, wh = -5.0, 1.5
    wxb, wzb = body_wind_m_s(wx, wh, state[2])
    windy = evaluate_model(ac, state, speeds, environment=Environment(wx, wh)).derivative
    air_state = state.copy()
    air_state[0] -= wxb
    air_state[1] -= wzb
    still = evaluate_model(ac, air_state, speeds).derivative
    q = state[3]
    expected = still + np.array([-q * wzb, q * wxb, 0.0, 0.0, wx, wh])
    assert np.allclose(windy, expected, rtol=1e-10, atol=1e-10)
    assert abs(windy[0] - evaluate_model(ac, state, speeds).derivative[0]) > 0.05   # wind matters


def test_mass_and_thrust_factors_by_hand(default_aircraft):
    """At hover trim the lift thrust is the weight: with 5 % more mass ẇ = g (1 − 1/1.05); with
    the lift rotors' thrust 10 % low ẇ = 0.1 g · (m / m) = 0.1 g."""
    ac = default_aircraft
    omega, thrust, power = hover_trim(ac)
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0, ac.mission.altitude_m])
    speeds = np.array([omega, omega, 0.0])
    g = ac.gravity_m_s2
    heavy = evaluate_model(ac, state, speeds, environment=Environment(mass_factor=1.05))
    assert heavy.derivative[1] == pytest.approx(g * (1 - 1 / 1.05), abs=2e-3)
    weak = evaluate_model(ac, state, speeds, environment=Environment(thrust_factor=(0.9, 0.9, 1.0),
                                                                     power_factor=(1.2, 1.2, 1.0)))
    assert weak.derivative[1] == pytest.approx(0.1 * g, abs=2e-3)
    assert weak.rotor_power_w[0] == pytest.approx(1.2 * power, rel=1e-9)


def test_one_minus_cosine_gust_by_hand():
    t = np.array([0.9, 1.0, 1.5, 2.0, 3.0, 3.1])
    v = one_minus_cosine_gust_m_s(t, 5.0, 1.0, 2.0)
    assert np.allclose(v, [0.0, 0.0, 2.5, 5.0, 0.0, 0.0], atol=1e-12)


def test_dryden_scales_by_hand():
    # h = 100 m = 328.08 ft: k = 0.177 + 0.000823 h = 0.44701; moderate W20 = 30 kt = 15.4333 m/s
    s = dryden_low_altitude_scales(100.0, "moderate")
    k = 0.177 + 0.000823 * 328.084
    assert s.sigma_w_m_s == pytest.approx(1.54333, rel=1e-5)
    assert s.sigma_u_m_s == pytest.approx(1.54333 / k**0.4, rel=1e-5)      # 2.1298
    assert s.length_w_m == pytest.approx(100.0, rel=1e-5)
    assert s.length_u_m == pytest.approx(328.084 / k**1.2 * 0.3048, rel=1e-5)   # 262.8 m
    with pytest.raises(ValueError, match="'turbulence'"):
        dryden_low_altitude_scales(100.0, "strong")


def test_dryden_turbulence_has_its_intensity_and_correlation_length():
    s = dryden_low_altitude_scales(100.0, "severe")
    v, dt = 30.0, 0.02
    d = DrydenTurbulence(s, seed=7)
    x = np.array([d.step(dt, v) for _ in range(200_000)])          # 4000 s, ~460 L_u
    assert x[:, 0].std() == pytest.approx(s.sigma_u_m_s, rel=0.1)
    assert x[:, 1].std() == pytest.approx(s.sigma_w_m_s, rel=0.1)
    lag = int(round(s.length_u_m / v / dt))                           # one correlation length
    r = np.corrcoef(x[:-lag, 0], x[lag:, 0])[0, 1]
    assert r == pytest.approx(math.exp(-1), abs=0.08)
    # the vertical filter's autocorrelation at ξ = L_w: (1 − ξ/2L) e^(−ξ/L) = 0.5/e = 0.184
    lag_w = int(round(s.length_w_m / v / dt))
    assert np.corrcoef(x[:-lag_w, 1], x[lag_w:, 1])[0, 1] == pytest.approx(0.5 / math.e, abs=0.08)
    again = DrydenTurbulence(s, seed=7)
    assert np.array_equal(np.array([again.step(dt, v) for _ in range(100)]), x[:100])   # seeded


def test_compiled_step_flies_the_same_disturbed_model_as_the_numeric_step(default_aircraft):
    ac = default_aircraft
    omega, _, _ = hover_trim(ac)
    d = Disturbance(wind_x_m_s=-5.0, wind_h_m_s=0.5, gust_m_s=3.0, gust_start_s=0.1, gust_length_s=0.3,
                    turbulence="moderate", seed=11, mass_factor=1.04, thrust_factor=(0.97, 1.0, 1.02),
                    power_factor=(1.05, 1.0, 0.98))
    runs = {}
    for compiled in (True, False):
        sim = Simulator(ac, compiled=compiled, disturbance=d)
        # (the cruise rotor well above its windmilling range: at low Ω in inflow its BEM has several
        # roots, and the numeric solve takes the smallest while Newton follows its own branch)
        speeds = [[omega * (1 - k / 400), omega * (1 - k / 380), 150.0 + k] for k in range(96)]
        if compiled:
            sim.step_many(speeds)
        else:
            for s in speeds:
                sim.set_rotor_speeds(s)
                sim.step()
        runs[compiled] = sim.sim.state.copy(), sim.sim.energy_j
    (x_c, e_c), (x_n, e_n) = runs[True], runs[False]
    assert np.all(np.abs(x_c - x_n) <= 1e-8 * (np.abs(x_n) + 1e-3))
    assert abs(e_c - e_n) <= 1e-8 * e_n
    still = Simulator(ac, compiled=False)
    for s in speeds:
        still.set_rotor_speeds(s)
        still.step()
    assert abs(still.sim.state[5] - x_n[5]) > 0.01          # the disturbances did something


@pytest.mark.parametrize("fields, name", [
    ({"wind_x_m_s": float("nan")}, "wind_x_m_s"), ({"wind_h_m_s": math.inf}, "wind_h_m_s"),
    ({"gust_m_s": 40.0}, "gust_m_s"), ({"gust_direction": "sideways"}, "gust_direction"),
    ({"gust_length_s": 0.0}, "gust_length_s"), ({"turbulence": "moderate"}, "seed"),
    ({"turbulence": "extreme", "seed": 1}, "turbulence"), ({"mass_factor": 3.0}, "mass_factor"),
    ({"thrust_factor": (1.0, 1.0)}, "thrust_factor"), ({"power_factor": (1.0, 0.1, 1.0)}, "power_factor"),
])
def test_bad_disturbances_are_refused_naming_the_field(fields, name):
    with pytest.raises(DisturbanceError, match=f"'{name}'"):
        Disturbance(**fields)
    with pytest.raises(DisturbanceError, match="unknown"):
        Disturbance.from_dict({"wind_m_s": 3})
