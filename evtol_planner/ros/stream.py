"""The setpoint stream: which setpoints go out when, on the sim's clock. Pure (no rclpy): the
planner node feeds it the sim's states and the steady clock, and publishes what it returns.

Plan time runs on the sim's clock, measured from the stamps of its states (clock_rate.py), so a
sim at any real-time factor, or one that falls behind on an overloaded machine, sets the pace.
The stream leads the sim by ``lead_s`` wall seconds at the sim's clock rate:

- STREAM_LEAD_S when the setpoints act on the flown state (the tracking law): a longer lead is
  a longer delay in its loop;
- OPEN_LOOP_LEAD_S when they are the plan's alone: they do not age, and the lead rides out a
  loaded machine's stalls (gaps of 0.1–1.3 s between 50 Hz ticks measured with a sim, the
  re-plan worker's start and a subscriber on two cores).

The sim anchors the plan's start on the first setpoint it receives, so the stream starts at
plan time 0 exactly, waits until a sim listens, and starts again from 0 (once per start) when
the sim's first state shows it anchored later than LATE_ANCHOR_S into the stream."""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from evtol_planner.ros.clock_rate import ClockRate

STREAM_LEAD_S = 0.07       # closed loop: the sim's 50 ms jitter buffer + margin, wall seconds
OPEN_LOOP_LEAD_S = 2.0     # open loop, wall seconds
STREAM_BURST_MAX = 200     # setpoints per tick at most (a fast sim's clock: several per tick)
CLOCK_RATE_WINDOW_S = 0.5  # the sim's clock rate is measured over at least this much wall time
LATE_ANCHOR_S = 0.25       # plan time a sim may miss of the start before the stream starts again


@dataclass(frozen=True)
class FlownState:
    """A sim state of this stream: its plan time, the sim's stamp and flight time, the state
    vector (u, w, θ, q, x, h) and when it arrived (steady clock)."""
    plan_time_s: float
    stamp_s: float
    flight_time_s: float
    state: np.ndarray
    received_s: float


@dataclass(frozen=True)
class Setpoint:
    """One setpoint of the guidance policy at ``plan_time_s``: rotor speeds, elevator, and the
    plan's pitch and pitch rate for the sim's pitch hold (None without a tail)."""
    plan_time_s: float
    lift_front_rad_s: float
    lift_rear_rad_s: float
    cruise_rad_s: float
    elevator_rad: float
    pitch_reference: tuple[float, float] | None


def missed_start_s(plan_time_s: float, flight_time_s: float) -> float:
    """Plan time a sim skipped of a stream's start, from its first state of the stream: its
    flight time starts with the first setpoint it received, and that setpoint's plan time is
    the anchor, so plan time − flight time (≤ 0 once it re-anchored on a later stream start)."""
    return max(0.0, plan_time_s - flight_time_s)


class SetpointStream:
    """The stream of one guidance policy at a time (``start``), ``period_s`` of plan time apart.
    Thread-safe: the node's intake thread calls ``on_state``, its stream thread ``tick``."""

    def __init__(self, period_s: float, default_rate: float = 1.0):
        self.period_s, self.default_rate = float(period_s), float(default_rate)
        self.clock_rate = ClockRate(CLOCK_RATE_WINDOW_S)
        self.lock = threading.RLock()
        self.guidance = None            # the policy being streamed, None when idle
        self.start_s = 0.0              # steady clock at the stream's start (or when a sim first listened)
        self.stream_t_s = 0.0           # plan time reached, never backwards
        self.last_sent_s: float | None = None
        self.latest: FlownState | None = None
        self.waiting_for_sim = False
        self._check_anchor = False

    # -- the sim's side --------------------------------------------------------------------------
    def sim_rate(self) -> float:
        """Sim seconds per wall second: measured from the states' stamps, else ``default_rate``."""
        return self.clock_rate.rate if self.clock_rate.rate is not None else self.default_rate

    def on_state(self, now_s: float, stamp_s: float, plan_time_s: float, flight_time_s: float, state) -> float:
        """A sim state; → plan time the sim missed of the stream's start (0 unless the stream
        must start again, which it then does)."""
        self.clock_rate.add(now_s, stamp_s)
        self.latest = FlownState(float(plan_time_s), float(stamp_s), float(flight_time_s),
                                 np.asarray(state, dtype=float), float(now_s))
        with self.lock:
            if not (self._check_anchor and self.last_sent_s is not None and plan_time_s >= 0):
                return 0.0
            self._check_anchor = False
            missed = missed_start_s(plan_time_s, flight_time_s)
            if missed <= LATE_ANCHOR_S or self.guidance is None:
                return 0.0
            self._begin(self.guidance, now_s)
            return missed

    def flown_state(self) -> FlownState | None:
        """The latest state flown on a stream (plan time ≥ 0), or None."""
        s = self.latest
        return s if s is not None and s.plan_time_s >= 0 else None

    # -- the stream ------------------------------------------------------------------------------
    def start(self, guidance, now_s: float) -> None:
        with self.lock:
            self._begin(guidance, now_s)
            self._check_anchor = True

    def stop(self) -> None:
        with self.lock:
            self.guidance = None

    def _begin(self, guidance, now_s):
        self.guidance, self.start_s = guidance, float(now_s)
        self.stream_t_s, self.last_sent_s = 0.0, None

    def lead_s(self, guidance) -> float:
        return STREAM_LEAD_S if guidance.closed_loop else OPEN_LOOP_LEAD_S

    def plan_time_s(self, now_s: float) -> float:
        """The stream's plan time: once the sim flies this stream, the latest state's plan time
        moved on by the sim's clock since that state's stamp (the clock now from its states,
        right after a stall too, when the latest state is a stale one), plus the lead at the
        sim's rate. Before that, time since the start at the sim's rate plus the lead. Never
        backwards (a plan time going back would start a new stream on the sim)."""
        with self.lock:
            rate = self.sim_rate()
            lead = self.lead_s(self.guidance) * rate
            t = (now_s - self.start_s) * rate + lead
            s = self.latest
            if s is not None and s.received_s >= self.start_s and 0.0 <= s.plan_time_s <= t + max(1.0, rate):
                clock_now = self.clock_rate.clock_at(now_s)
                sim_t = (s.plan_time_s + (now_s - s.received_s) * rate if clock_now is None
                         else s.plan_time_s + clock_now - s.stamp_s)
                t = sim_t + lead
            self.stream_t_s = max(self.stream_t_s, t)
            return self.stream_t_s

    def tick(self, now_s: float, sim_listening: bool) -> list[Setpoint]:
        """The setpoints due up to the plan time now, ``period_s`` apart (at most
        STREAM_BURST_MAX; the rest next tick). Nothing while no sim listens: the stream's time
        starts when one does, with plan time 0. The stream ends (``guidance`` None) with the
        setpoint at the plan's end; the sim then holds it."""
        with self.lock:
            guidance = self.guidance
            if guidance is None:
                return []
            if self.last_sent_s is None and not sim_listening:
                self.start_s, self.waiting_for_sim = float(now_s), True
                return []
            self.waiting_for_sim = False
            t = self.plan_time_s(now_s)
            times = [0.0] if self.last_sent_s is None else []
            sent = 0.0 if self.last_sent_s is None else self.last_sent_s
            while t - sent > 1.5 * self.period_s:
                if len(times) >= STREAM_BURST_MAX:
                    break
                sent += self.period_s
                times.append(sent)
            else:
                if t > sent or not times:
                    times.append(t)
            flown = self.flown_state()
            seen = () if flown is None else (flown.state, flown.plan_time_s)
            out = [self._setpoint(guidance, ti, seen) for ti in times]
            self.last_sent_s = times[-1]
            if self.last_sent_s >= guidance.end_s:
                self.guidance = None
            return out

    @staticmethod
    def _setpoint(guidance, t_s, seen) -> Setpoint:
        end = min(t_s, guidance.end_s)
        front, rear, cruise = (float(v) for v in guidance.setpoint(end, *seen))
        pitch = guidance.pitch_reference(t_s)
        return Setpoint(float(t_s), front, rear, cruise, float(guidance.elevator_rad(end)),
                        None if pitch is None else (float(pitch[0]), float(pitch[1])))
