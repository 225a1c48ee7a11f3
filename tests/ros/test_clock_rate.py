"""The sim's clock and its rate as the planner measures them from the stamps of its states
(ros/clock_rate.py): a burst of queued states, a sim that falls behind, the clock right after a
stall, a restarted sim. Pure: no ROS."""
import pytest


def test_the_sims_clock_rate_survives_a_burst_of_queued_states():
    """The planner's estimate of the sim's clock rate (clock_rate.ClockRate, window 0.5 s):
    states of a sim at 0.25× every 0.08 s of wall time; the planner stalls 4.5 s in a solve and
    then takes the last 10 queued states (its subscription's depth) at once, and states arrive
    on time again. The 9 stale ones of the burst are left out, and the rate stays within 2 %
    of 0.25 at every sample (an estimate too high leads the stream on the sim by the lead's
    factor: the rate over the last 0.5 s of arrivals is (10 × 0.02 + 0.02) / 0.1 s = 2.2 after
    the burst; one too low loses the lead)."""
    from evtol_planner.ros.clock_rate import ClockRate
    from evtol_planner.ros.stream import CLOCK_RATE_WINDOW_S
    rate = ClockRate(CLOCK_RATE_WINDOW_S)
    period, rtf = 0.08, 0.25
    measured = []
    for k in range(30):                                          # on time
        rate.add(k * period, k * period * rtf)
        measured.append(rate.rate)
    stall_end = 29 * period + 4.5
    queued = [stall_end - (9 - i) * period for i in range(10)]   # stamped when sent, arriving at once
    for i, sent in enumerate(queued):
        rate.add(stall_end + 1e-5 * i, sent * rtf)
        measured.append(rate.rate)
    for k in range(1, 20):                                       # on time again
        rate.add(stall_end + k * period, (stall_end + k * period) * rtf)
        measured.append(rate.rate)
    measured = [m for m in measured if m is not None]
    assert len(measured) >= 55 and rate.stale_samples == 9
    assert all(m == pytest.approx(rtf, rel=0.02) for m in measured), (min(measured), max(measured))


def test_the_sims_clock_rate_follows_a_sim_that_falls_behind():
    """A sim at 1× that falls to 0.5× (an overloaded machine): its states fall behind the
    estimate and are stale for a window (0.5 s) on end, then they are taken again, and the
    rate is 0.5 (within 1 %) 0.8 s after the change; no rate before a span of 0.1 s."""
    from evtol_planner.ros.clock_rate import ClockRate
    rate = ClockRate(0.5)
    rate.add(0.0, 0.0)
    rate.add(0.05, 0.05)
    assert rate.rate is None
    t = c = 0.05
    for _ in range(20):
        t, c = t + 0.05, c + 0.05
        rate.add(t, c)
    assert rate.rate == pytest.approx(1.0)
    for _ in range(16):
        t, c = t + 0.05, c + 0.025
        rate.add(t, c)
    assert rate.rate == pytest.approx(0.5, rel=0.01) and rate.clock_at(t) == pytest.approx(c)


def test_the_sims_clock_now_is_right_after_a_stall():
    """The sim's clock now (ClockRate.clock_at), which paces the stream: a sim at 1× with states
    every 0.02 s; the planner stalls 1.5 s and takes the last 10 queued states at once (the
    newest stamped 0.2 s ago... the oldest 0.38 s ago, all arriving now). Right after the
    burst the estimate is within 10 ms of the true clock, where the newest state moved on by
    its arrival time is 0.2 s behind it (the stream's lead lost to each stall)."""
    from evtol_planner.ros.clock_rate import ClockRate
    rate = ClockRate(0.5)
    for k in range(100):                                   # 2 s on time, a little delivery delay
        rate.add(k * 0.02 + 0.003, k * 0.02)
    assert rate.clock_at(1.98 + 0.003) == pytest.approx(1.98, abs=0.005)
    now = 1.98 + 1.5
    queued = [now - 0.2 - 0.02 * (9 - i) for i in range(10)]
    for i, stamp in enumerate(queued):
        rate.add(now + 1e-5 * i, stamp)
    latest_moved_on = queued[-1] + (now + 1e-4 - (now + 9e-5)) * rate.rate
    assert rate.clock_at(now + 1e-4) == pytest.approx(now, abs=0.01)
    assert now - latest_moved_on > 0.19
    assert rate.clock_at(now) <= now + 1e-9                # a lower bound: never ahead of the clock


def test_the_sims_clock_is_measured_again_when_another_sim_starts():
    """A sim killed at a clock of 10 s and another started 5 s later, its clock from 0 (the
    restart tests' case): the first state of the new clock starts the estimate again, and the
    clock now is the new one at once (the old samples, moved on, would put it 15 s ahead)."""
    from evtol_planner.ros.clock_rate import ClockRate
    rate = ClockRate(0.5)
    for k in range(51):
        rate.add(k * 0.02, 9.0 + k * 0.02)
    assert rate.clock_at(1.0) == pytest.approx(10.0)
    rate.add(6.0, 0.0)
    assert rate.clock_at(6.02) == pytest.approx(0.02)
    for k in range(1, 20):
        rate.add(6.0 + k * 0.02, k * 0.02)
    assert rate.rate == pytest.approx(1.0) and rate.clock_at(6.4) == pytest.approx(0.4)
