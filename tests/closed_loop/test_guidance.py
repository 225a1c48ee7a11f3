"""Closed-loop guidance (closed_loop/guidance.py, flight.py, run_summary.py): plans from any
state, the tracking law, fast-mode flights under disturbances, the plan in force. (The same over
ROS: tests/ros/test_closed_loop_run.py.)"""
import json
import math

import numpy as np
import pytest



@pytest.fixture(scope="module")
def planner(default_aircraft):
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest, resolve_request
    cache = ProblemCache(default_aircraft)
    req = resolve_request(PlanRequest(), default_aircraft)
    return cache, req, cache.solve(req)


@pytest.mark.parametrize("start", [dict(initial_u_m_s=5.0), dict(initial_u_m_s=20.0, initial_altitude_offset_m=-5.0),
                                   dict(initial_u_m_s=30.0, initial_w_m_s=2.0, initial_theta_rad=0.05,
                                        initial_altitude_offset_m=5.0),
                                   dict(initial_u_m_s=40.0, initial_altitude_offset_m=3.0)])
def test_plans_from_mid_transition_states_converge_and_approach_the_band(planner, start, default_aircraft):
    from evtol_planner.request import PlanRequest, resolve_request
    cache, _, _ = planner
    req = resolve_request(PlanRequest(intervals=20, **start), default_aircraft)
    sol = cache.solve(req, warm_start=False)
    assert sol.success, sol.attempts
    x0 = sol.states[0]
    assert x0[0] == pytest.approx(start["initial_u_m_s"], abs=1e-6)
    assert x0[5] - req.altitude_m == pytest.approx(start.get("initial_altitude_offset_m", 0.0), abs=1e-6)
    final = sol.states[-1]
    assert final[5] == pytest.approx(req.altitude_m, abs=1e-6)                   # h_f = h_0
    assert final[0] * math.cos(final[2]) + final[1] * math.sin(final[2]) >= req.final_speed_m_s - 1e-6
    band = default_aircraft.mission.altitude_band_m
    offset = abs(start.get("initial_altitude_offset_m", 0.0))
    tau = sol.time_s / sol.duration_s
    allowed = band + max(0.0, offset - band) * (1 - tau)                          # the funnel
    # IPOPT relaxes bounds by bound_relax_factor 1e-8 of |bound| (≈ 1e-6 m at h = 103 m)
    assert np.all(np.abs(sol.states[:, 5] - req.altitude_m) <= allowed + 1e-5)


def test_a_replan_starts_at_the_state_it_is_given_and_the_stream_fades_into_it(planner, default_aircraft):
    """The re-plan's first state is the flown one; its first rotor speeds are free, so the
    stream fades from the replaced plan's speeds (at the instant the re-plan takes over, now_s)
    into the re-plan's over BLEND_S: no jump, then the re-plan's own."""
    from evtol_planner.closed_loop.guidance import BLEND_S, Guidance, GuidanceConfig
    cache, req, sol = planner
    g = Guidance(cache, req, sol, GuidanceConfig(mode="closed_loop"))
    t, now = 4.0, 4.1
    x = g.reference.state(t) + np.array([0.3, 0.2, 0.0, 0.0, 0.0, 0.1])
    # this re-plan takes 48 IPOPT iterations on a Xeon with AVX-512 and at most 45 elsewhere (the
    # machine's floating-point paths), against the flights' cap of 45 (REPLAN_MAX_ITERATIONS): its
    # start and fade are under test here, not the cap (a re-plan that misses it is tested below)
    from evtol_planner.ocp.ipopt import REPLAN_MAX_ITERATIONS
    record, new = g.replan(t, x, max_iterations=2 * REPLAN_MAX_ITERATIONS)
    assert record.success, record.status
    assert np.allclose(new.states[0][[0, 1, 2, 3, 5]], x[[0, 1, 2, 3, 5]], atol=1e-6)
    # the rest of the transition (free final time: the perturbed start moves T, measured +1.2 s)
    assert new.duration_s == pytest.approx(sol.duration_s - t, abs=2.0)
    old = g.reference
    assert g.accept(record, new, now_s=now) and g.reference.start_s == t
    own = lambda s: np.asarray(g.reference.schedule(s - t))
    assert np.allclose(g.reference.speeds(now), old.speeds(now), atol=1e-9)             # no jump
    half = now + 0.5 * BLEND_S
    assert np.allclose(g.reference.speeds(half), 0.5 * (old.speeds(half) + own(half)), atol=1e-9)
    assert np.allclose(g.reference.speeds(now + BLEND_S + 0.01), own(now + BLEND_S + 0.01), atol=1e-12)
    assert np.max(np.abs(own(now) - old.speeds(now))) > 1e-3        # the re-plan's own speeds differ there


def test_tracking_law_signs_by_hand(planner, default_aircraft):
    """Below the plan the lift rotors speed up together; pitching down against the plan (q
    below the plan's: the pitch loop alone) the front ones speed up and the rear ones slow
    down; slow against the plan the cruise rotor speeds up."""
    from evtol_planner.closed_loop.guidance import Guidance, GuidanceConfig
    cache, req, sol = planner
    g = Guidance(cache, req, sol, GuidanceConfig(mode="closed_loop"))
    t = 2.0
    ref = g.reference.state(t)
    base = g.setpoint(t, ref)
    assert np.allclose(base, g.reference.speeds(t), rtol=1e-3)        # on the plan: no correction
    low = g.setpoint(t, ref - np.array([0, 0, 0, 0, 0, 0.5]))
    assert low[0] > base[0] + 0.5 and low[1] > base[1] + 0.5
    nose_low = g.setpoint(t, ref - np.array([0, 0, 0, 0.05, 0, 0]))
    assert nose_low[0] > base[0] and nose_low[1] < base[1]
    slow = g.setpoint(t, ref - np.array([1.0, 0, 0, 0, 0, 0]))
    assert slow[2] > base[2] + 0.5


def test_under_a_vertical_gust_closed_loop_holds_the_bounds_where_open_loop_does_not(planner):
    """Fast mode, the benchmark's gust scenario: 5 m/s up from 5 s for 2 s."""
    from evtol_planner.closed_loop.flight import fly
    from evtol_planner.closed_loop.guidance import GuidanceConfig
    from evtol_planner.sim.disturbances import Disturbance
    cache, req, sol = planner
    gust = Disturbance(gust_m_s=5.0, gust_start_s=5.0, gust_length_s=2.0)
    runs = {mode: fly(cache, req, sol, gust, GuidanceConfig(mode=mode)).summary(req.final_speed_m_s)
            for mode in ("open_loop", "closed_loop")}
    print(json.dumps(runs, indent=1, default=str)[:3000])
    closed, open_ = runs["closed_loop"], runs["open_loop"]
    assert closed["max_altitude_deviation_m"] <= 2.0 and abs(closed["final_speed_error_m_s"]) <= 1.0
    assert open_["max_altitude_deviation_m"] > 2.0                     # measured 4.4 m
    assert closed["replans"] > 40 and closed["success"] and not open_["success"]


def test_a_failing_replan_leaves_the_previous_plan_in_force(planner):
    from evtol_planner.closed_loop.guidance import Guidance, GuidanceConfig
    cache, req, sol = planner
    g = Guidance(cache, req, sol, GuidanceConfig(mode="closed_loop"))
    before = g.reference
    record, new = g.replan(3.0, g.reference.state(3.0), max_iterations=0)
    assert new is None and not record.success
    assert not g.accept(record, None) and g.reference is before
    assert g.summary()["failed_replans"] == 1


@pytest.mark.parametrize("fields, name", [({"mode": "feedback"}, "execution_mode"),
                                          ({"replan_rate_hz": -1.0}, "replan_rate_hz"),
                                          ({"replan_rate_hz": math.nan}, "replan_rate_hz")])
def test_bad_guidance_settings_name_the_field(fields, name):
    from evtol_planner.closed_loop.guidance import GuidanceConfig
    from evtol_planner.request import RequestError
    with pytest.raises(RequestError, match=f"'{name}'"):
        GuidanceConfig(**fields)


@pytest.mark.parametrize("fields, name", [({"initial_u_m_s": -3.0}, "initial_u_m_s"),
                                          ({"initial_altitude_offset_m": math.inf}, "initial_altitude_offset_m"),
                                          ({"initial_theta_rad": 2.0}, "initial_theta_rad"),
                                          ({"initial_u_m_s": 10.0, "transcription": "paper"}, "transcription")])
def test_bad_initial_states_name_the_field(fields, name, default_aircraft):
    from evtol_planner.request import PlanRequest, RequestError, resolve_request
    with pytest.raises(RequestError, match=f"'{name}'"):
        resolve_request(PlanRequest(**fields), default_aircraft)


def test_the_plans_end_is_that_of_the_plan_in_force():
    """The run takes the flown final speed at the end of the last re-plan that took over, not
    at the latest end of any plan: a re-plan that shortens the transition (from 19.23 s to
    10 + 8.66 s here) ends it there, and after it the sim holds the final setpoint (over those
    0.57 s the held setpoint flew the gust run 1.06 m/s past its target). A failed re-plan
    never is the plan in force, and with no re-plan it is the goal's plan."""
    from types import SimpleNamespace as Plan

    from evtol_planner.closed_loop.run_summary import plan_in_force
    first = Plan(success=True, start_time_s=0.0, duration_s=19.23)
    early = Plan(success=True, start_time_s=4.0, duration_s=15.5)
    last = Plan(success=True, start_time_s=10.0, duration_s=8.66)
    failed = Plan(success=False, start_time_s=12.0, duration_s=9.0)
    assert plan_in_force(first, [first, early, last, failed]) is last
    assert plan_in_force(first, [last, first, early]) is last                 # in any order of arrival
    assert plan_in_force(first, []) is first and plan_in_force(first, [failed]) is first
