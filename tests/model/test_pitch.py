"""Longitudinal moments (model/pitch.py) against hand calculations, the GUAM configuration, and
the cruise trim (trim.py) against an independent evaluation of the model."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from evtol_planner import cli
from evtol_planner.config import CONFIG_DIR, ConfigError, aircraft_from_dict, load_aircraft
from evtol_planner.model import pitch
from evtol_planner.model.aircraft import evaluate_model
from evtol_planner.model.atmosphere import density_kg_m3
from evtol_planner.model.dynamics import RotorForces, state_derivative
from evtol_planner.model.wing import Wing
from evtol_planner.request import RequestError
from evtol_planner.trim import TrimError, cruise_trim

GUAM = CONFIG_DIR / "lift_plus_cruise_guam.yaml"
TAIL = pitch.Tail(surface=Wing(area_m2=2.0, aspect_ratio=4.0, oswald_efficiency=0.8, zero_lift_drag_coefficient=0.01,
                               lift_slope_per_rad=4.0, incidence_rad=0.02),
                  position_m=(-4.0, -1.0), elevator_effectiveness=0.6, elevator_limit_rad=0.5,
                  downwash_per_lift_coefficient=0.06)


def test_moment_of_a_force_and_the_velocity_at_a_point_by_hand():
    # M = z F_x − x F_z: (100, −1000) N at (2, −0.5) m → −50 + 2000
    assert pitch.pitching_moment_nm((2.0, -0.5), 100.0, -1000.0) == pytest.approx(1950.0, abs=1e-12)
    # lift (up, F_z < 0) behind the CG pitches down; thrust above the CG pitches down
    assert pitch.pitching_moment_nm((-4.0, 0.0), 0.0, -10.0) == pytest.approx(-40.0)
    assert pitch.pitching_moment_nm((0.0, -1.0), 10.0, 0.0) == pytest.approx(-10.0)
    # v + ω × r at (−4, −1) with q = 0.1: (20 − 0.1, 1 + 0.4)
    assert pitch.local_air_velocity_m_s((-4.0, -1.0), 20.0, 1.0, 0.1) == pytest.approx((19.9, 1.4))


def test_tail_forces_by_hand():
    rho, cl_wing, delta = 1.2, 0.8, 0.1
    fx, fz, lift, alpha_t = pitch.tail_forces_body_n(TAIL, 20.0, 1.0, 0.1, cl_wing, delta, rho)
    flow = math.atan2(1.4, 19.9) - 0.06 * 0.8                  # local flow, less the downwash
    a_t = flow + 0.02 + 0.6 * 0.1
    cl = 4.0 * a_t
    cd = 0.01 + cl**2 / (math.pi * 4.0 * 0.8)
    q_bar = 0.5 * 1.2 * (19.9**2 + 1.4**2)
    L, D = q_bar * 2.0 * cl, q_bar * 2.0 * cd
    assert alpha_t == pytest.approx(a_t, rel=1e-12) and lift == pytest.approx(L, rel=1e-12)
    assert fx == pytest.approx(-D * math.cos(flow) + L * math.sin(flow), rel=1e-12)
    assert fz == pytest.approx(-D * math.sin(flow) - L * math.cos(flow), rel=1e-12)


def test_guam_moment_about_the_cg_is_the_sum_of_its_terms_by_hand():
    ac = load_aircraft(GUAM)
    b, t, wing = ac.balance, ac.balance.tail, ac.wing
    ts = t.surface
    u, w, q, h, delta = 40.0, 3.0, 0.05, 100.0, 0.2
    rotors = RotorForces(3000.0, 2500.0, 1800.0, 1e4, 1e4, 5e4)
    xdot, extras = state_derivative(ac, (u, w, 0.07, q, 0.0, h), rotors, elevator_rad=delta)
    rho = float(density_kg_m3(h))
    # wing at its aerodynamic centre (x_w, z_w): local velocity, eqs 8–13, r × F and q̄ S c̄ C_m
    (xw, zw), (xt, zt), (xp, zp) = b.wing_position_m, t.position_m, b.cruise_rotor_position_m
    uw, ww = u + q * zw, w - q * xw
    aw = math.atan2(ww, uw)
    clw = wing.lift_slope_per_rad * (aw + wing.incidence_rad)
    cdw = wing.zero_lift_drag_coefficient + clw**2 / (math.pi * wing.aspect_ratio * wing.oswald_efficiency)
    qw = 0.5 * rho * (uw**2 + ww**2)
    Lw, Dw = qw * wing.area_m2 * clw, qw * wing.area_m2 * cdw
    fxw, fzw = -Dw * math.cos(aw) + Lw * math.sin(aw), -Dw * math.sin(aw) - Lw * math.cos(aw)
    ut, wt = u + q * zt, w - q * xt
    flow = math.atan2(wt, ut) - t.downwash_per_lift_coefficient * clw
    clt = ts.lift_slope_per_rad * (flow + ts.incidence_rad + t.elevator_effectiveness * delta)
    cdt = ts.zero_lift_drag_coefficient + clt**2 / (math.pi * ts.aspect_ratio * ts.oswald_efficiency)
    qt = 0.5 * rho * (ut**2 + wt**2)
    Lt, Dt = qt * ts.area_m2 * clt, qt * ts.area_m2 * cdt
    fxt, fzt = -Dt * math.cos(flow) + Lt * math.sin(flow), -Dt * math.sin(flow) - Lt * math.cos(flow)
    moment = (4 * (3000.0 * ac.front_arm_m - 2500.0 * ac.rear_arm_m)          # eq 21, real arms
              + zw * fxw - xw * fzw + qw * wing.area_m2 * b.wing_mean_chord_m * b.wing_pitching_moment_coefficient
              + zt * fxt - xt * fzt
              + zp * 1800.0)                                                   # the pusher above the CG
    assert xdot[3] * ac.pitch_inertia_kg_m2 == pytest.approx(moment, rel=1e-10)
    assert extras["tail_lift_n"] == pytest.approx(Lt, rel=1e-10)
    # the tail's force enters eqs 1–2
    m, g = ac.mass_kg, ac.gravity_m_s2
    assert xdot[1] == pytest.approx(q * u + g * math.cos(0.07) + (fzw + fzt - 4 * 5500.0) / m, rel=1e-10)


def test_without_a_balance_the_paper_model_has_no_aerodynamic_moment():
    for ac in (load_aircraft(), replace(load_aircraft(GUAM), balance=None)):
        assert ac.name == "lift_plus_cruise" or ac.balance is None
        rotors = RotorForces(3000.0, 2500.0, 1800.0, 0.0, 0.0, 0.0)
        xdot, _ = state_derivative(ac, (40.0, 3.0, 0.07, 0.05, 0.0, 100.0), rotors, elevator_rad=0.3)
        n = ac.lift_rotors_per_group
        assert xdot[3] * ac.pitch_inertia_kg_m2 == pytest.approx(n * (3000.0 * ac.front_arm_m - 2500.0 * ac.rear_arm_m),
                                                                 rel=1e-12)


def test_the_tail_damps_pitch_and_the_elevator_pitches_down():
    ac = load_aircraft(GUAM)
    state = np.array([50.0, 6.0, 0.12, 0.0, 0.0, 100.0])

    def q_dot(q=0.0, delta=0.0):
        s = state.copy()
        s[3] = q
        return evaluate_model(ac, s, [0.0, 0.0, 90.0], elevator_rad=delta).derivative[3]
    assert q_dot(q=0.1) < q_dot(q=0.0) < q_dot(q=-0.1)
    assert q_dot(delta=0.1) < q_dot(delta=0.0)


def test_the_guam_configuration_carries_the_build_scripts_values():
    ac = load_aircraft(GUAM)
    assert ac.mass_kg == 2653 and ac.pitch_inertia_kg_m2 == pytest.approx(21833)
    assert (ac.front_arm_m, ac.rear_arm_m) == (2.741, 1.566)
    assert 2 * ac.lift_rotor.radius_m == pytest.approx(3.048) and 2 * ac.cruise_rotor.radius_m == pytest.approx(2.743, abs=1e-3)
    # Helmbold's finite-wing slope at the wing's and the tail's aspect ratios
    for slope, ar in ((ac.wing.lift_slope_per_rad, ac.wing.aspect_ratio),
                      (ac.balance.tail.surface.lift_slope_per_rad, ac.balance.tail.surface.aspect_ratio)):
        assert slope == pytest.approx(2 * math.pi * ar / (2 + math.sqrt(ar**2 + 4)), rel=2e-3)
    assert ac.balance.tail.downwash_per_lift_coefficient == pytest.approx(2 / (math.pi * ac.wing.aspect_ratio), rel=2e-3)


def test_a_bad_balance_names_the_field():
    import yaml
    data = yaml.safe_load(GUAM.read_text())
    data["balance"]["tail"]["position_m"] = [-4.6, -1.0, 0.0]
    with pytest.raises(ConfigError, match=r"tail: field 'position_m' must be \[x, z\]"):
        aircraft_from_dict(data, "guam", CONFIG_DIR)
    data = yaml.safe_load(GUAM.read_text())
    data["balance"]["tail"]["elevator_limit_rad"] = 2.0
    with pytest.raises(ConfigError, match="elevator_limit_rad' = 2.0 is outside the allowed range"):
        aircraft_from_dict(data, "guam", CONFIG_DIR)


def test_guam_cruise_trim_is_an_equilibrium_of_the_model():
    ac = load_aircraft(GUAM)
    trims = [cruise_trim(ac, v) for v in (45.0, 50.0, 55.0, 60.0)]
    for t in trims:
        state = [t.speed_m_s * math.cos(t.theta_rad), t.speed_m_s * math.sin(t.theta_rad), t.theta_rad, 0, 0, 100.0]
        out = evaluate_model(ac, state, [0.0, 0.0, t.cruise_rotor_speed_rad_s], elevator_rad=t.elevator_rad)
        assert np.max(np.abs(out.derivative[[0, 1, 3]])) < 1e-5           # u̇, ẇ [m/s²], q̇ [rad/s²]
        assert abs(out.derivative[5]) < 1e-6                             # level: ḣ = 0
        assert abs(t.elevator_rad) <= ac.balance.tail.elevator_limit_rad
        assert t.cruise_power_w == pytest.approx(out.rotor_power_w[2]) and t.cruise_power_w < ac.limits.cruise_power_max_w
        # wing + tail + thrust carry the weight
        assert t.wing_lift_n + t.tail_lift_n + t.cruise_thrust_n * math.sin(t.theta_rad) == \
            pytest.approx(ac.mass_kg * ac.gravity_m_s2, rel=0.02)
    thetas = [t.theta_rad for t in trims]
    assert all(a > b for a, b in zip(thetas, thetas[1:]))               # faster: less attitude
    assert math.radians(4) < thetas[-1] < thetas[0] < math.radians(12)


def test_no_trim_is_a_clear_error():
    ac = load_aircraft(GUAM)
    with pytest.raises(TrimError, match="no trim at 20 m/s.*elevator is at its limit"):
        cruise_trim(ac, 20.0)
    with pytest.raises(RequestError, match="--speed-m-s"):
        cruise_trim(ac, float("nan"))


def test_trim_cli(capsys):
    assert cli.main(["trim", "--config", str(GUAM), "--speed-m-s", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("theta_rad", "elevator_rad", "cruise_rotor_speed_rad_s", "cruise_power_w"):
        assert np.isfinite(out[key])
    assert cli.main(["trim", "--config", str(GUAM), "--speed-m-s", "20"]) == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("evtol-planner trim: no trim at 20 m/s") and len(err.splitlines()) == 1
    assert cli.main(["trim", "--speed-m-s", "500"]) == 2


def _plan(times, states, speeds):
    from evtol_planner.model.dynamics import ROTOR_GROUPS, STATE_NAMES
    states, speeds = np.asarray(states, dtype=float), np.asarray(speeds, dtype=float)
    from evtol_planner.plan import Plan
    return Plan(duration_s=float(times[-1]), control_points={g: speeds[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
                time_s=list(times), states={n: states[:, i].tolist() for i, n in enumerate(STATE_NAMES)},
                rotor_speed_rad_s={g: speeds[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)})


def test_pitch_authority_of_the_lift_rotors_by_hand():
    from evtol_planner.model.aircraft import hover_trim
    from evtol_planner.model.rotor_map import rotor_map
    from evtol_planner.pitch_authority import pitch_authority
    ac = replace(load_aircraft(), front_arm_m=2.0, rear_arm_m=1.0)
    omega, _, _ = hover_trim(ac)
    hover = [0.1, 0.0, 0.0, 0.0, 0.0, 100.0]
    a = pitch_authority(ac, _plan([0.0, 1.0, 2.0], [hover] * 3, [[omega, omega, 0.0], [omega + 3, omega - 3, 0.0],
                                                                  [0.0, 0.0, 0.0]]))
    m = rotor_map(ac.lift_rotor)
    rho = float(density_kg_m3(100.0))
    t = lambda w: float(m.loads(w, 0.0, rho)[0])
    # the speed at the power limit: P(Ω*) = P_max
    lo, hi = 0.0, 400.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if float(m.loads(mid, 0.0, rho)[2]) > ac.limits.lift_power_max_w else (mid, hi)
    t_max, t_min = t(lo), t(0.0)
    for k, (w1, w2) in enumerate(((omega, omega), (omega + 3, omega - 3))):
        t1, t2 = t(w1), t(w2)
        s = t1 + t2
        used = 4 * (2.0 * t1 - 1.0 * t2)
        top = 4 * (s * 2.0 - max(t_min, s - t_max) * 3.0)          # T₂ as low as the front rotor allows
        bottom = 4 * (s * 2.0 - min(t_max, s - t_min) * 3.0)
        assert a["rotor_moment_nm"][k] == pytest.approx(used, rel=1e-9)
        assert a["rotor_max_nm"][k] == pytest.approx(top, rel=1e-6) and a["rotor_min_nm"][k] == pytest.approx(bottom, rel=1e-6)
        assert a["margin_nm"][k] == pytest.approx(min(top - used, used - bottom), rel=1e-6)
    assert a["margin_nm"][2] == pytest.approx(0.0, abs=1e-6)     # stopped lift rotors hold no differential
    assert a["summary"]["min_margin_time_s"] == 2.0 and not a["summary"]["elevator"]
    assert np.allclose(a["rotor_share"][:2], 1.0)


def test_pitch_authority_adds_the_elevator_of_a_tail():
    from evtol_planner.pitch_authority import pitch_authority
    ac = load_aircraft(GUAM)
    trim = cruise_trim(ac, 50.0)
    state = [50 * math.cos(trim.theta_rad), 50 * math.sin(trim.theta_rad), trim.theta_rad, 0.0, 0.0, 100.0]
    plan = _plan([0.0], [state], [[0.0, 0.0, trim.cruise_rotor_speed_rad_s]])
    a = pitch_authority(ac, plan, elevator_rad=[trim.elevator_rad])
    t = ac.balance.tail
    q_bar = 0.5 * float(density_kg_m3(100.0)) * 50.0**2
    per_rad = -t.position_m[0] * q_bar * t.surface.area_m2 * t.surface.lift_slope_per_rad * t.elevator_effectiveness   # ≈ l_t ∂L_t/∂δ
    # nose down: δ from trim to +30°; nose up: to −30° (positive δ lifts the tail)
    assert a["nose_down_reserve_nm"][0] == pytest.approx(per_rad * (t.elevator_limit_rad - trim.elevator_rad), rel=0.08)
    assert a["nose_up_reserve_nm"][0] == pytest.approx(per_rad * (t.elevator_limit_rad + trim.elevator_rad), rel=0.08)
    assert a["rotor_share"][0] < 0.01     # the elevator carries the control moment (stopped rotors: ~3 N each)


def test_the_casadi_model_has_the_same_moments():
    """The optimizer's and the sim kernel's symbolic model (model/symbolic.py, CasADi back end)
    at the numeric model's inflow angles gives the numeric ẋ of the GUAM aircraft, tail and
    moments included."""
    from evtol_planner.model.symbolic import bem_node_function
    ac = load_aircraft(GUAM)
    node = bem_node_function(ac)
    p = [ac.mass_kg, ac.lift_rotor.radius_m, ac.cruise_rotor.radius_m]
    for state, speeds in (([40.0, -1.0, 0.08, 0.05, 0.0, 100.0], [60.0, 55.0, 120.0]),
                          ([15.0, -0.5, -0.05, -0.1, 0.0, 100.0], [110.0, 100.0, 90.0])):
        out = evaluate_model(ac, np.array(state), np.array(speeds))
        phi = np.concatenate([out.phi_rad[0][0], out.phi_rad[0][1], out.phi_rad[1]])
        xdot = np.asarray(node(state=state, omega=speeds, phi=phi, p=p)["xdot"]).ravel()
        assert np.allclose(xdot, out.derivative, rtol=1e-8, atol=1e-9)
        assert abs(out.derivative[3]) > 1e-3      # the moments are not trivially zero here
