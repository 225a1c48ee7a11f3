"""The elevator as a control: its place in z, its spline, bounds and rate limit in the optimizer,
the simulator flying it, the pitch hold, and the GUAM plan checked through the full model."""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import GUAM_CONFIG

from evtol_planner.config import load_aircraft
from evtol_planner.model.aircraft import evaluate_model, hover_trim
from evtol_planner.ocp.layout import Layout
from evtol_planner.request import PlanRequest, RequestError, resolve_request

GUAM = GUAM_CONFIG


@pytest.fixture(scope="module")
def guam():
    return load_aircraft(GUAM)


@pytest.fixture(scope="module")
def guam_plan(guam):
    from evtol_planner.ocp.cache import ProblemCache
    cache = ProblemCache(guam)
    req = resolve_request(PlanRequest(), guam)
    return cache, req, cache.solve(req)


def test_layout_places_the_elevator_blocks_and_round_trips():
    plain, tail = Layout(5, 9, 9), Layout(5, 9, 9, elevator=True)
    assert plain.size == 3 * 5 + 1 + 6 * 9 + 3 * 9            # the tailless layout is the paper's
    assert tail.size == plain.size + 5 + 9
    assert plain.point_index().shape == (10, 9) and tail.point_index().shape == (11, 9)
    rng = np.random.default_rng(1)
    c, T, X, om = rng.normal(size=(3, 5)), 12.5, rng.normal(size=(6, 9)), rng.normal(size=(3, 9))
    ce, de = rng.normal(size=5) * 0.2, rng.normal(size=9) * 0.2
    v = tail.split(tail.pack(c, T, om, X, ce, de))
    for got, want in ((v["controls"], c), (v["duration"], T), (v["states"], X), (v["rotor_speeds"], om),
                      (v["elevator_controls"], ce), (v["elevator"], de)):
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    z = tail.pack(c, T, om, X, ce, de)
    assert z[tail.index("elevator", 0, 4)] * 0.5 == pytest.approx(de[4])          # σ_δ = 0.5 rad
    assert z[tail.point_index()[9, 3]] * 0.5 == pytest.approx(de[3])             # δ_k in w_k before T
    assert plain.split(plain.pack(c, T, om, X))["elevator"] is None


def test_regularization_adds_the_elevator_bending_energy():
    from evtol_planner.ocp.layout import ELEVATOR_SCALE_RAD
    from evtol_planner.ocp.regularization import Regularization
    from evtol_planner.ocp.splines import curvature_gram_matrix
    lay = Layout(6, 7, 7, elevator=True)
    reg = Regularization(0.0, 0.0, 250.0)
    knots = np.array([0.3, 0.1, -0.2, 0.05, 0.0, 0.2])
    z = lay.pack(np.zeros((3, 6)), 0.0, np.zeros((3, 7)), np.zeros((6, 7)), knots, np.zeros(7))
    H = reg.hessian(lay)
    K = curvature_gram_matrix(6)
    assert 0.5 * z @ (H @ z) * 1e7 == pytest.approx(250.0 * knots @ K @ knots, rel=1e-10)
    assert reg.value_j(np.zeros((3, 6)), 10.0, knots) == pytest.approx(250.0 * knots @ K @ knots, rel=1e-12)
    assert ELEVATOR_SCALE_RAD == 0.5


def test_request_checks_the_initial_elevator(guam):
    limit = guam.balance.tail.elevator_limit_rad
    assert resolve_request(PlanRequest(initial_elevator_rad=0.1), guam).initial_elevator_rad == 0.1
    with pytest.raises(RequestError, match="initial_elevator_rad"):
        resolve_request(PlanRequest(initial_elevator_rad=limit + 0.01), guam)
    with pytest.raises(RequestError, match="has no tail"):
        resolve_request(PlanRequest(initial_elevator_rad=0.1), load_aircraft())
    with pytest.raises(RequestError, match="transcription"):
        resolve_request(PlanRequest(transcription="paper"), guam)
    from evtol_planner.ocp.problem import TransitionProblem
    with pytest.raises(RequestError, match="march carries no elevator"):       # built directly, too
        TransitionProblem(guam, transcription="paper")


def test_simulator_flies_the_elevator_as_the_numeric_model(guam):
    from evtol_planner.sim.setpoints import SetpointError
    from evtol_planner.sim.simulator import Simulator
    sim = Simulator(guam)
    omega = hover_trim(guam)[0]
    state = np.array([25.0, 0.5, 0.04, 0.01, 0.0, guam.mission.altitude_m])
    for delta in (-0.3, 0.0, 0.25):
        sim.reset()
        sim.sim.state[:] = state
        sim.set_rotor_speeds([omega, 0.9 * omega, 160.0], elevator_rad=delta)
        sim.step()
        ref = evaluate_model(guam, state, [omega, 0.9 * omega, 160.0], elevator_rad=delta)
        assert sim.last_outputs.derivative == pytest.approx(ref.derivative, rel=1e-7, abs=1e-9)
    # the elevator matters: 0.55 rad of it changes q̇ by its tail moment (hand estimate below)
    d_lo = evaluate_model(guam, state, [omega, 0.9 * omega, 160.0], elevator_rad=-0.3).derivative[3]
    d_hi = evaluate_model(guam, state, [omega, 0.9 * omega, 160.0], elevator_rad=0.25).derivative[3]
    tail = guam.balance.tail
    q_bar = 0.5 * 1.225 * (25.0**2) * 0.97                  # ρ at the mission altitude ≈ 0.97 ρ₀ (±3 %)
    estimate = tail.position_m[0] * q_bar * tail.surface.area_m2 * tail.surface.lift_slope_per_rad \
        * tail.elevator_effectiveness * 0.55 / guam.pitch_inertia_kg_m2
    assert d_hi - d_lo == pytest.approx(estimate, rel=0.1)
    # batched steps with a per-step elevator equal single steps
    a, b = Simulator(guam), Simulator(guam)
    for s in (a, b):
        s.sim.state[:] = state
        s.set_rotor_speeds([omega, omega, 160.0])
    deltas = np.linspace(0.0, 0.2, 16)
    a.step_many(np.tile([omega, omega, 160.0], (16, 1)), deltas)
    for d in deltas:
        b.set_rotor_speeds([omega, omega, 160.0], elevator_rad=d)
        b.step()
    assert a.sim.state == pytest.approx(b.sim.state, rel=1e-9, abs=1e-12) and a.elevator_rad == 0.2
    with pytest.raises(SetpointError, match=r"'elevator_rad' = 0.6 is outside the allowed range \[-0.5236, 0.5236\]"):
        a.set_rotor_speeds([omega, omega, 160.0], elevator_rad=0.6)
    with pytest.raises(SetpointError, match="elevator_rad"):
        a.step_many(np.tile([omega, omega, 160.0], (2, 1)), [0.0, math.nan])


def test_tailless_simulator_accepts_only_a_zero_elevator():
    from evtol_planner.sim.setpoints import SetpointError, validate_elevator
    ac = load_aircraft()
    assert validate_elevator(0.0, ac) == 0.0            # an old stream's default
    with pytest.raises(SetpointError, match=r"\[-0.0, 0.0\] \('.*' has no tail\)"):
        validate_elevator(0.01, ac)


def test_setpoint_schedule_interpolates_the_elevator_with_the_speeds():
    from evtol_planner.sim.setpoints import SetpointSchedule
    s = SetpointSchedule()
    s.push(0.0, np.array([100.0, 100.0, 50.0, 0.0]), 2.0)
    s.push(0.1, np.array([110.0, 90.0, 60.0, 0.2]), 2.0)
    assert s.due(2.05) == pytest.approx([105.0, 95.0, 55.0, 0.1])


def test_pitch_hold_gain_from_the_tail(guam):
    from evtol_planner.model.pitch_hold import PitchHold
    hold = PitchHold(frequency_rad_s=2.0, damping_ratio=0.5, min_speed_m_s=10.0)
    tail = guam.balance.tail
    state = [40.0, 0.0, 0.05, 0.0, 0.0, 0.0]             # sea level: ρ = 1.225
    assert tail.position_m[0] == pytest.approx(-4.651)
    m_delta = tail.position_m[0] * 0.5 * 1.225 * 1600.0 * tail.surface.area_m2 * tail.surface.lift_slope_per_rad * 0.6
    assert hold.elevator_moment_nm_per_rad(guam, state) == pytest.approx(m_delta, rel=1e-6)
    # nose 0.01 rad low and 0.02 rad/s: δ_fb = I (ω² 0.01 + 2ζω 0.02) / M_δ (nose-up needs δ < 0)
    want = guam.pitch_inertia_kg_m2 * (4.0 * 0.01 + 2.0 * 0.02) / m_delta
    plan_state = [40.0, 0.0, 0.06, 0.02, 0.0, 0.0]
    assert hold.elevator_rad(guam, state, plan_state, 0.1) == pytest.approx(0.1 + want, rel=1e-6) and want < 0
    assert hold.elevator_rad(guam, state, [40, 0, 5.0, 0, 0, 0], 0.0) == pytest.approx(-tail.elevator_limit_rad)
    hover = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0]                # the gain is capped below min_speed
    assert hold.elevator_moment_nm_per_rad(guam, hover) == pytest.approx(m_delta * 100.0 / 1600.0, rel=1e-6)
    slow = [5.0, 0.0, 0.05, 0.0, 0.0, 0.0]                # … and the feedback fades in as V²/V_h²
    full = guam.pitch_inertia_kg_m2 * (4.0 * 0.01 + 2.0 * 0.02) / (m_delta * 100.0 / 1600.0)
    assert hold.elevator_rad(guam, slow, [5.0, 0.0, 0.06, 0.02, 0.0, 0.0], 0.0) == pytest.approx(0.25 * full, rel=1e-6)


def test_the_simulator_flies_the_pitch_hold_at_every_step(guam):
    """With a pitch reference the simulator flies the hold itself: the elevator of a step is the
    planned one plus δ_fb by hand (test above) on the state at that step's start, so 8 steps in
    one call are the 8 single-step calls. In cruise trim at 50 m/s and 0.02 rad nose low of it,
    the error follows the hold's second order (ω = 3, ζ = 0.8) over its first 0.5 s and stays
    within 5 % of itself from 3 s on; the airframe alone, on the same controls, still has 29 %
    of it at 4 s."""
    from evtol_planner.model.atmosphere import density_kg_m3
    from evtol_planner.trim import cruise_trim
    from evtol_planner.sim.simulator import Simulator
    trim = cruise_trim(guam, 50.0)
    theta_ref = trim.theta_rad
    state = np.array([50.0 * math.cos(theta_ref), 50.0 * math.sin(theta_ref), theta_ref - 0.02, 0.0, 0.0,
                      guam.mission.altitude_m])
    speeds, planned = [0.0, 0.0, trim.cruise_rotor_speed_rad_s], trim.elevator_rad
    a, b = Simulator(guam), Simulator(guam)
    for s in (a, b):
        s.sim.state[:] = state
    a.step_many([speeds], [planned], pitch_reference=[[theta_ref, 0.0]])
    tail = guam.balance.tail
    m_delta = tail.position_m[0] * 0.5 * float(density_kg_m3(state[5])) * 50.0**2 * tail.surface.area_m2 \
        * tail.surface.lift_slope_per_rad * tail.elevator_effectiveness
    by_hand = planned + guam.pitch_inertia_kg_m2 * 9.0 * 0.02 / m_delta
    assert a.elevator_rad == pytest.approx(by_hand, rel=1e-6) and a.elevator_rad < planned     # nose up: δ_e down
    # one call of 8 steps = 8 calls of one (each step's feedback on its own start state)
    a.sim.state[:] = state
    a.step_many(np.tile(speeds, (8, 1)), np.full(8, planned), pitch_reference=np.tile([theta_ref, 0.0], (8, 1)))
    for _ in range(8):
        b.step_many([speeds], [planned], pitch_reference=[[theta_ref, 0.0]])
    assert a.sim.state == pytest.approx(b.sim.state, rel=1e-10, abs=1e-12)
    assert a.elevator_rad == pytest.approx(b.elevator_rad, rel=1e-10)
    # the error dynamics over 4 s, on the reference and without it (the same controls)
    w, z = 3.0, 0.8
    wd = w * math.sqrt(1 - z * z)
    ideal = lambda t: math.exp(-z * w * t) * (math.cos(wd * t) + z * w / wd * math.sin(wd * t))   # e/e₀, ė₀ = 0
    errors = {}
    for held in (True, False):
        sim = Simulator(guam)
        sim.sim.state[:] = state
        errors[held] = []
        for _ in range(8):              # 0.5 s each
            refs = np.tile([theta_ref, 0.0], (100, 1)) if held else None
            sim.step_many(np.tile(speeds, (100, 1)), np.full(100, planned), pitch_reference=refs)
            errors[held].append((theta_ref - sim.sim.state[2]) / 0.02)
    print(errors)
    assert errors[True][0] == pytest.approx(ideal(0.5), abs=0.05)      # the hold's moment dominates at first
    assert max(abs(e) for e in errors[True][5:]) < 0.05                # from 3 s: within 5 % (measured 2 %)
    assert errors[False][-1] > 0.25                                     # alone: 29 % left at 4 s (the hold: 1 %)


def test_a_pitch_reference_is_checked(guam):
    """A setpoint's pitch hold: refused for a tailless aircraft and outside ±π/2, ±π, naming the
    field and its range; without it the reference is NaN (no hold). The simulator refuses a
    reference for a tailless aircraft and a half-given one."""
    from evtol_planner.sim.setpoints import SetpointError, validate_pitch_reference
    from evtol_planner.sim.simulator import Simulator
    tailless = load_aircraft()
    assert validate_pitch_reference(True, 0.1, -0.2, guam) == (0.1, -0.2)
    assert all(math.isnan(v) for v in validate_pitch_reference(False, 5.0, 9.0, tailless))
    with pytest.raises(SetpointError, match=r"field 'pitch_hold' = True needs a tail \('lift_plus_cruise' has none\)"):
        validate_pitch_reference(True, 0.0, 0.0, tailless)
    with pytest.raises(SetpointError, match=r"field 'pitch_ref_rad' = 1.6 is outside the allowed range \[-1.5708, 1.5708\]"):
        validate_pitch_reference(True, 1.6, 0.0, guam)
    with pytest.raises(SetpointError, match=r"field 'pitch_rate_ref_rad_s' = nan is outside the allowed range \[-3.1416, 3.1416\]"):
        validate_pitch_reference(True, 0.0, math.nan, guam)
    omega = hover_trim(tailless)[0]
    with pytest.raises(ValueError, match="field 'pitch_reference' needs a tail"):
        Simulator(tailless).step_many([[omega, omega, 0.0]], [0.0], pitch_reference=[[0.0, 0.0]])
    Simulator(tailless).step_many([[omega, omega, 0.0]], [0.0], pitch_reference=[[math.nan, math.nan]])   # none: flown
    with pytest.raises(ValueError, match="a finite θ and q per step, or NaN for both"):
        Simulator(guam).step_many([[omega, omega, 0.0]], [0.0], pitch_reference=[[0.0, math.nan]])


def test_guam_plan_uses_the_elevator_within_its_bounds_and_rate(guam, guam_plan):
    from evtol_planner.ocp.resimulate import schedule_from_plan
    from evtol_planner.plan import plan_from_solution
    _, req, sol = guam_plan
    assert sol.success, sol.status
    tail = guam.balance.tail
    assert np.all(np.abs(sol.elevator_rad) <= tail.elevator_limit_rad * (1 + 1e-7))   # IPOPT relaxes bounds by 1e-8
    plan = plan_from_solution(sol, guam)
    assert len(plan.elevator_rad) == len(plan.time_s)
    assert len(plan.elevator_control_points_rad) == req.num_control_points
    schedule = schedule_from_plan(plan, guam)
    assert schedule.elevator_rad(sol.time_s) == pytest.approx(sol.elevator_rad, abs=1e-8)
    t = np.linspace(0.0, sol.duration_s, 4001)
    rate = np.gradient(schedule.elevator_rad(t), t)
    assert np.abs(rate).max() <= tail.elevator_rate_limit_rad_s * 1.02   # held at the points, between them ~
    # the elevator does work, and the plan ends trimmed in pitch (q̇_f = 0), checked through
    # the numeric BEM model; the same end flown with the elevator at 0 would pitch
    assert np.ptp(sol.elevator_rad) > 0.1
    end = sol.states[-1], sol.rotor_speed_rad_s[-1]
    assert abs(evaluate_model(guam, *end, elevator_rad=sol.elevator_rad[-1]).derivative[3]) < 1e-3
    assert abs(evaluate_model(guam, *end, elevator_rad=0.0).derivative[3]) > 0.05


def test_guam_plan_flies_within_half_a_percent_with_the_pitch_hold(guam, guam_plan):
    """The simulator (the full BEM) flies the plan's controls with the pitch hold: E and the
    final speed within 0.5 %; without it the unstable airframe diverges."""
    from evtol_planner.closed_loop.flight import fly
    from evtol_planner.closed_loop.guidance import GuidanceConfig
    from evtol_planner.ocp.resimulate import schedule_from_plan
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.sim.simulator import Simulator
    cache, req, sol = guam_plan
    flight = fly(cache, req, sol, config=GuidanceConfig(mode="open_loop"))
    assert flight.energy_j == pytest.approx(sol.energy_j, rel=5e-3)
    assert flight.final_speed_m_s == pytest.approx(req.final_speed_m_s, rel=5e-3)
    assert flight.max_altitude_deviation_m < 1.0
    theta_plan = np.interp(flight.time_s, sol.time_s, sol.states[:, 2])
    assert np.abs(flight.states[:, 2] - theta_plan).max() < 0.01
    feedback = flight.elevator_rad - flight.guidance.reference.elevator_rad(flight.time_s)
    assert 0 < np.abs(feedback).max() < 0.1
    # the same controls without the pitch hold
    sim = Simulator(guam, 1 / 200, req.altitude_m)
    schedule = schedule_from_plan(plan_from_solution(sol, guam), guam)
    t = np.arange(int(sol.duration_s * 200)) / 200
    sim.step_many(schedule(t), schedule.elevator_rad(t))
    assert abs(sim.sim.state[2] - sol.states[-1, 2]) > 0.1


def test_plan_message_carries_the_elevator(guam_plan, guam):
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.ros.convert import plan_from_msg, plan_to_msg
    _, _, sol = guam_plan
    plan = plan_from_solution(sol, guam)
    back = plan_from_msg(plan_to_msg(plan))
    assert back.elevator_rad == pytest.approx(plan.elevator_rad)
    assert back.elevator_control_points_rad == pytest.approx(plan.elevator_control_points_rad)
    from evtol_msgs.msg import RotorSpeedSetpoint
    assert RotorSpeedSetpoint().elevator_rad == 0.0        # an old stream without it: 0


def test_plan_plot_has_an_elevator_panel(guam_plan, guam, tmp_path, monkeypatch):
    import matplotlib.figure
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.plots import plot_plan
    _, _, sol = guam_plan
    seen, original = [], matplotlib.figure.Figure.savefig

    def spy(fig, *args, **kwargs):
        seen.extend(ax.get_ylabel() for ax in fig.axes)
        return original(fig, *args, **kwargs)
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    path = plot_plan(plan_from_solution(sol, guam), guam, tmp_path / "p.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "elevator δ_e [deg]" in seen
