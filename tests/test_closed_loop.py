"""Closed-loop guidance (evtol_planner/guidance.py, flight.py): plans from any state, the
tracking law, fast-mode flights under disturbances, and the same over ROS on real processes."""
import json
import math
import os
import subprocess
import re
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import stop

BIN = Path(sys.executable).parent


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
    from evtol_planner.guidance import BLEND_S, Guidance, GuidanceConfig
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
    from evtol_planner.guidance import Guidance, GuidanceConfig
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
    from evtol_planner.flight import fly
    from evtol_planner.guidance import GuidanceConfig
    from sim_node.disturbances import Disturbance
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
    from evtol_planner.guidance import Guidance, GuidanceConfig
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
    from evtol_planner.guidance import GuidanceConfig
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


@pytest.mark.parametrize("argv, name", [(["--turbulence", "moderate"], "seed"), (["--wind-m-s", "nan,0"], "wind_x_m_s"),
                                        (["--wind-m-s", "3"], "wind_m_s"), (["--mass-factor", "9"], "mass_factor"),
                                        (["--gust-m-s", "3", "--gust-length-s", "-1"], "gust_length_s"),
                                        (["--namespace", "ac1"], "namespace"), (["--namespace", "/1ac"], "namespace")])
def test_run_refuses_bad_disturbances_in_one_line(argv, name):
    proc = subprocess.run([str(BIN / "evtol-planner"), "run", *argv], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert f"'{name}'" in proc.stderr and "Traceback" not in proc.stderr + proc.stdout
    assert len(proc.stderr.strip().splitlines()) == 1


def _run(tmp_path, name, *flags):
    out = tmp_path / f"{name}.json"
    proc = subprocess.run([str(BIN / "evtol-planner"), "run", "--summary-json", str(out), *flags],
                          capture_output=True, text=True, timeout=400)
    print(proc.stdout[-2500:], proc.stderr[-2500:])
    assert proc.returncode == 0
    return json.loads(out.read_text()), proc.stdout


@pytest.mark.ros
def test_ros_closed_loop_run_under_the_gust_holds_the_bounds_where_open_loop_does_not(tmp_path):
    """Planner, sim and run client as processes on loopback, in real time (at 2× the re-plans
    arrive twice as late in plan time and the tracking loop sees twice the delay)."""
    gust = ["--gust-m-s", "5", "--gust-start-s", "5", "--gust-length-s", "2"]
    closed, text = _run(tmp_path, "closed", "--closed-loop", *gust, "--record", str(tmp_path), "--name", "clgust")
    assert "re-plans:" in text and "closed loop" in text
    # the recording holds the plan, every re-plan that took effect and the flown path, and its
    # Rerun review shows them (telemetry/rerun_export.py reads them back with bag.py)
    from evtol_planner.telemetry.rerun_export import collect
    bag = next(tmp_path.glob("*_clgust"))
    plan, replans, states, _ = collect(bag)
    assert plan is not None and plan.start_time_s == 0.0
    assert len(replans) == closed["replans"] - closed["failed_replans"] and len(replans) > 3
    assert all(r.start_time_s > 0 for r in replans) and len(states) > 800        # 17 s at 50 Hz
    assert list(bag.glob("*.rrd"))
    open_, _ = _run(tmp_path, "open", *gust)
    for key in ("final_speed_m_s", "planned_final_speed_m_s", "max_altitude_deviation_m", "energy_j", "replans",
                "replan_latency_s", "faults"):
        assert key in closed and key in open_
    assert set(closed["replan_latency_s"]) == {"p50", "p95", "max"}
    assert closed["max_altitude_deviation_m"] <= 2.0
    assert abs(closed["final_speed_m_s"] - 45.0) <= 1.0
    assert closed["replans"] > 10 and open_["replans"] == 0
    assert open_["max_altitude_deviation_m"] > 2.0


@pytest.fixture()
def nodes():
    env = dict(os.environ, PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1")
    procs = [subprocess.Popen([str(BIN / exe), "--ros-args", *args], env=env)
             for exe, args in (("evtol-planner-node", ["-p", "default_intervals:=20"]), ("evtol-sim-node", []))]
    import rclpy
    rclpy.init()
    node = rclpy.create_node("closed_loop_test")
    yield node
    node.destroy_node()
    rclpy.shutdown()
    for p in procs:
        stop(p)


def _spin(node, seconds, cond=lambda: False):
    import rclpy
    end = time.monotonic() + seconds
    while time.monotonic() < end and not cond():
        rclpy.spin_once(node, timeout_sec=0.05)
    return cond()


def _closed_loop_goal(node, feedback, states, plans):
    from rclpy.action import ActionClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from evtol_msgs.action import PlanTransition
    from evtol_msgs.msg import AircraftState, TransitionPlan
    node.create_subscription(AircraftState, "/sim/state", states.append, 100)
    node.create_subscription(TransitionPlan, "/planner/latest_plan", plans.append,
                             QoSProfile(depth=200, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                        reliability=ReliabilityPolicy.RELIABLE))
    client = ActionClient(node, PlanTransition, "/planner/plan_transition")
    assert client.wait_for_server(timeout_sec=60)
    assert _spin(node, 300, lambda: any(i.node_name == "sim" for i in
                                        node.get_subscriptions_info_by_topic("/planner/rotor_setpoints")))
    goal = PlanTransition.Goal(execute=True, execution_mode="closed_loop")
    future = client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    assert _spin(node, 30, future.done) and future.result().accepted
    return future.result()


@pytest.mark.ros
def test_ros_cancel_stops_the_replans_and_holds_the_last_setpoint(nodes):
    feedback, states, plans = [], [], []
    handle = _closed_loop_goal(nodes, feedback, states, plans)
    assert _spin(nodes, 60, lambda: sum(f.phase == "executing" for f in feedback) >= 5)
    cancel = handle.cancel_goal_async()
    assert _spin(nodes, 10, cancel.done)
    result = handle.get_result_async()
    assert _spin(nodes, 10, result.done)
    replans_at_cancel, plans_at_cancel = len(feedback), len(plans)
    _spin(nodes, 3.0)
    assert len(feedback) == replans_at_cancel and len(plans) == plans_at_cancel   # no re-plan after it
    from evtol_msgs.msg import RotorTelemetry
    rotors = []
    nodes.create_subscription(RotorTelemetry, "/sim/rotors", rotors.append, 50)
    _spin(nodes, 1.5)
    speeds = np.array([[r.lift_front_speed_rad_s, r.lift_rear_speed_rad_s, r.cruise_speed_rad_s] for r in rotors])
    assert len(speeds) > 10 and np.ptp(speeds, axis=0).max() < 1e-9                # the last setpoint, held


@pytest.mark.ros
def test_ros_replan_failures_injected_mid_flight_keep_the_previous_plan(nodes):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    feedback, states, plans = [], [], []
    handle = _closed_loop_goal(nodes, feedback, states, plans)
    assert _spin(nodes, 60, lambda: sum(f.phase == "executing" for f in feedback) >= 5)
    setter = nodes.create_client(SetParameters, "/planner/set_parameters")
    assert setter.wait_for_service(timeout_sec=10)
    value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=0)
    future = setter.call_async(SetParameters.Request(parameters=[Parameter(name="replan_max_iterations", value=value)]))
    assert _spin(nodes, 10, future.done) and future.result().results[0].successful
    injected_at, plans_at = len(feedback), len(plans)
    result = handle.get_result_async()
    assert _spin(nodes, 90, result.done)
    after = [f for f in feedback[injected_at + 1:] if f.phase == "executing"]
    assert len(after) >= 5 and all(f.replan_status == "Maximum_Iterations_Exceeded" for f in after)
    assert len(plans) <= plans_at + 1                    # (one re-plan may have been under way)
    assert result.result().result.success
    flown = [s for s in states if s.plan_time_s >= 0]
    assert flown[-1].plan_time_s > 14.0                 # flown to the end of the plan in force
    assert max(abs(s.h_m - 100.0) for s in flown) <= 2.0


@pytest.mark.ros
def test_ros_bad_input_is_refused_naming_the_field_and_the_nodes_keep_serving(nodes):
    """An unknown execution mode, closed loop without execute, NaN and unknown disturbance
    fields, turbulence without a seed: each refused with the field; then a good request works."""
    from evtol_msgs.srv import PlanTransition, SetDisturbance
    plan = nodes.create_client(PlanTransition, "/planner/plan")
    dist = nodes.create_client(SetDisturbance, "/sim/set_disturbance")
    assert plan.wait_for_service(timeout_sec=60) and dist.wait_for_service(timeout_sec=300)

    def call(client, request):
        future = client.call_async(request)
        assert _spin(nodes, 120, future.done)
        return future.result()
    for request, field in ((PlanTransition.Request(execution_mode="feedback"), "execution_mode"),
                           (PlanTransition.Request(execution_mode="closed_loop"), "execute"),
                           (PlanTransition.Request(initial_u_m_s=float("nan")), "initial_u_m_s")):
        r = call(plan, request)
        assert not r.success and f"'{field}'" in r.message
    for text, field in (('{"wind_x_m_s": NaN}', "wind_x_m_s"), ('{"turbulence": "moderate"}', "seed"),
                        ('{"gust_m_s": Infinity}', "gust_m_s"), ('{"wind": 3}', "unknown"), ("[1, 2]", "JSON object")):
        r = call(dist, SetDisturbance.Request(disturbance_json=text))
        assert not r.success and field in r.message, r.message
        assert json.loads(r.disturbance_json)["wind_x_m_s"] == 0.0            # the world is unchanged
    r = call(dist, SetDisturbance.Request(disturbance_json='{"wind_x_m_s": -5, "turbulence": "light", "seed": 3}'))
    assert r.success and json.loads(r.disturbance_json)["turbulence"] == "light"
    r = call(plan, PlanTransition.Request(initial_u_m_s=20.0))
    assert r.success, r.message


@pytest.mark.ros
def test_run_refuses_a_gust_after_the_plans_end():
    proc = subprocess.run([str(BIN / "evtol-planner"), "run", "--intervals", "20", "--closed-loop", "--gust-m-s", "3",
                           "--gust-start-s", "40"], capture_output=True, text=True, timeout=300)
    print(proc.stdout[-2000:], proc.stderr[-2000:])
    assert proc.returncode == 2
    # the range ends at the plan's duration (the 20-interval plan's, 17–20 s on the shipped configs)
    match = re.search(r"field 'gust_start_s' = 40.0 is outside the allowed range \[0, (\d+\.\d+)", proc.stderr)
    assert match and 17.0 <= float(match.group(1)) <= 20.0, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout


def test_the_plans_end_is_that_of_the_plan_in_force():
    """The run takes the flown final speed at the end of the last re-plan that took over, not
    at the latest end of any plan: a re-plan that shortens the transition (from 19.23 s to
    10 + 8.66 s here) ends it there, and after it the sim holds the final setpoint (over those
    0.57 s the held setpoint flew the gust run 1.06 m/s past its target). A failed re-plan
    never is the plan in force, and with no re-plan it is the goal's plan."""
    from types import SimpleNamespace as Plan

    from evtol_planner.run_summary import plan_in_force
    first = Plan(success=True, start_time_s=0.0, duration_s=19.23)
    early = Plan(success=True, start_time_s=4.0, duration_s=15.5)
    last = Plan(success=True, start_time_s=10.0, duration_s=8.66)
    failed = Plan(success=False, start_time_s=12.0, duration_s=9.0)
    assert plan_in_force(first, [first, early, last, failed]) is last
    assert plan_in_force(first, [last, first, early]) is last                 # in any order of arrival
    assert plan_in_force(first, []) is first and plan_in_force(first, [failed]) is first
