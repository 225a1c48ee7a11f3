"""The rate of a remote clock (the sim's, from the stamps of its states) against the local
steady clock, for pacing the setpoint stream (node.py).

The rate is Δ(stamp)/Δ(arrival) between the newest sample and the newest one that is at least
``window_s`` older by arrival time. Arrivals bunch: a planner busy in a solve takes the states
queued meanwhile in one burst, their stamps spread over seconds and their arrivals over
microseconds. A rate over the burst alone, or over the burst and a few arrivals after it, is
many times the true one (seen: 3.25 against 0.25 sim s per wall s, and the stream led the sim by
2.85 s). Taking the older end at least a window back puts the stall inside the span, where it
counts at its true length: the stamps advanced by rate × stall over it."""
from __future__ import annotations

from collections import deque


class ClockRate:
    def __init__(self, window_s: float, min_span_s: float = 0.1):
        self.window_s, self.min_span_s = float(window_s), float(min_span_s)
        self.samples: deque[tuple[float, float]] = deque()     # (arrival, stamp), oldest first
        self.rate: float | None = None                         # the latest measured, None before one

    def add(self, arrival_s: float, stamp_s: float) -> None:
        """A sample; keeps the newest one at least ``window_s`` older than it, and all since."""
        self.samples.append((float(arrival_s), float(stamp_s)))
        while len(self.samples) >= 2 and self.samples[1][0] <= arrival_s - self.window_s:
            self.samples.popleft()
        (w0, c0), (w1, c1) = self.samples[0], self.samples[-1]
        if w1 - w0 >= self.min_span_s and c1 >= c0:
            self.rate = (c1 - c0) / (w1 - w0)

    def clear(self) -> None:
        self.samples.clear()
        self.rate = None
