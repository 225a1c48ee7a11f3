"""The setpoint stream (ros/stream.py) without ROS: plan time 0 first and only once a sim
listens, the period and the lead, the sim's clock as its pace, a late anchor restarting it, and
its end. The guidance policy is a stand-in whose setpoint is its plan time."""
import numpy as np
import pytest

from evtol_planner.ros.stream import (LATE_ANCHOR_S, OPEN_LOOP_LEAD_S, STREAM_BURST_MAX, STREAM_LEAD_S,
                                      SetpointStream, missed_start_s)

PERIOD_S = 0.02


class Policy:
    def __init__(self, end_s=10.0, closed_loop=False):
        self.end_s, self.closed_loop, self.seen = end_s, closed_loop, []

    def setpoint(self, t_s, state=None, state_time_s=None):
        self.seen.append(state_time_s)
        return np.array([t_s, 2 * t_s, 3 * t_s])

    def elevator_rad(self, t_s):
        return -0.01 * t_s

    def pitch_reference(self, t_s):
        return None


def test_a_sim_that_missed_a_streams_start_is_told_from_its_first_state():
    """The planner streams again from plan time 0 when the sim's first state of the stream
    shows it anchored the plan on a setpoint more than LATE_ANCHOR_S into it."""
    assert missed_start_s(0.02, 0.02) == 0.0                 # anchored on plan time 0
    assert missed_start_s(1.37, 0.02) > LATE_ANCHOR_S        # anchored on plan time 1.35 (a late match)
    assert missed_start_s(0.10, 0.02) < LATE_ANCHOR_S        # a few setpoints lost: flown on
    assert missed_start_s(0.02, 15.3) == 0.0                 # re-anchored: a stream after another


def test_nothing_goes_out_until_a_sim_listens_and_then_plan_time_zero_first():
    stream = SetpointStream(PERIOD_S)
    stream.start(Policy(), now_s=100.0)
    assert stream.tick(101.0, sim_listening=False) == [] and stream.waiting_for_sim
    assert stream.tick(105.0, sim_listening=False) == []
    first = stream.tick(105.0, sim_listening=True)           # the stream's time starts now
    assert not stream.waiting_for_sim
    assert first[0].plan_time_s == 0.0
    # open loop at real time: plan time = elapsed + the open-loop lead, every period up to it
    times = [s.plan_time_s for s in first]
    assert times[-1] == pytest.approx(OPEN_LOOP_LEAD_S)
    assert np.allclose(np.diff(times[:-1]), PERIOD_S)
    assert times[-1] - times[-2] <= 1.5 * PERIOD_S + 1e-12
    sp = first[10]
    assert (sp.lift_front_rad_s, sp.lift_rear_rad_s, sp.cruise_rad_s) == pytest.approx(
        (sp.plan_time_s, 2 * sp.plan_time_s, 3 * sp.plan_time_s))
    assert sp.elevator_rad == pytest.approx(-0.01 * sp.plan_time_s) and sp.pitch_reference is None


def test_a_closed_loop_stream_leads_by_the_short_lead_and_a_burst_is_capped():
    stream = SetpointStream(PERIOD_S)
    stream.start(Policy(end_s=100.0, closed_loop=True), now_s=0.0)
    assert stream.tick(0.0, True)[-1].plan_time_s == pytest.approx(STREAM_LEAD_S)
    burst = stream.tick(10.0, True)                          # 10 s of setpoints due at once
    assert len(burst) == STREAM_BURST_MAX
    rest = stream.tick(10.0, True)                           # the rest next tick, from where it stopped
    assert rest[0].plan_time_s == pytest.approx(burst[-1].plan_time_s + PERIOD_S)


def test_the_sims_clock_paces_the_stream_and_plan_time_never_goes_back():
    """A sim at half real time: its states' stamps advance 0.5 s per wall second, so the plan
    time does too, with the lead at the sim's rate; the tracking law gets the flown state."""
    policy = Policy(end_s=100.0, closed_loop=True)
    stream = SetpointStream(PERIOD_S)
    stream.start(policy, now_s=0.0)
    stream.tick(0.0, True)
    for k in range(1, 41):                                   # 2 s of wall time, a state each 0.05 s
        wall = 0.05 * k
        stream.on_state(wall, stamp_s=50.0 + 0.5 * wall, plan_time_s=0.5 * wall, flight_time_s=0.5 * wall,
                        state=np.zeros(6))
    assert stream.sim_rate() == pytest.approx(0.5)
    t = stream.plan_time_s(2.0)
    assert t == pytest.approx(1.0 + 0.5 * STREAM_LEAD_S)
    assert stream.plan_time_s(1.0) == t                     # an earlier clock reading: never backwards
    stream.tick(2.0, True)
    assert policy.seen[-1] == pytest.approx(1.0)             # the latest flown state's plan time


def test_a_late_anchor_restarts_the_stream_from_plan_time_zero_once():
    stream = SetpointStream(PERIOD_S)
    stream.start(Policy(), now_s=0.0)
    stream.tick(0.0, True)
    missed = stream.on_state(0.5, stamp_s=0.5, plan_time_s=1.37, flight_time_s=0.02, state=np.zeros(6))
    assert missed == pytest.approx(1.35)
    assert stream.tick(0.5, True)[0].plan_time_s == 0.0      # streamed again from its start
    assert stream.on_state(0.6, stamp_s=0.6, plan_time_s=1.5, flight_time_s=0.02, state=np.zeros(6)) == 0.0


def test_the_stream_ends_with_the_setpoint_at_the_plans_end():
    policy = Policy(end_s=1.0)
    stream = SetpointStream(PERIOD_S)
    stream.start(policy, now_s=0.0)
    out = stream.tick(0.0, True)                              # the 2 s lead is past the 1 s plan
    assert stream.guidance is None
    assert out[-1].plan_time_s >= 1.0 and out[-1].cruise_rad_s == pytest.approx(3.0)   # evaluated at the end
    assert stream.tick(1.0, True) == []
