"""The rate of a remote clock (the sim's, from the stamps of its states) against the local
steady clock, and the remote clock now, for pacing the setpoint stream (node.py).

A sample arrives after it was stamped: its delay is unknown, never negative, and mostly small.
Arrivals bunch, though: a planner stalled in a solve or starved of CPU takes the states queued
meanwhile in one burst, stamped over the stall and arriving within microseconds. A rate
measured through such samples is wrong either way (seen, with the rate over the last 0.5 s of
arrivals: 3.25 against 0.25 sim s per wall s, and the stream led the sim by 2.85 s), and the
newest of them, moved on by the time since it arrived, is behind the clock by its delay (the
stream lost its lead to every stall). So this is a minimum-delay filter:

- The clock now (``clock_at``) is the largest of the samples' stamps, each moved on at the
  rate by the time since it arrived: each is a lower bound, the largest the tightest.
- A sample more than ``stale_s`` (in local seconds) behind that clock is stale: it is left out,
  so the rate is measured between samples of small delay only.
- The rate is Δ(stamp)/Δ(arrival) between the newest sample and the newest one at least
  ``window_s`` older, so a stall inside that span counts at its true length.
- A remote clock that really slows (an overloaded sim) sends only samples behind the
  estimate: once they have been stale for ``window_s`` on end, they are taken again, and the
  rate is measured through them.
- The sim's clock never goes back (docs/ros.md): a stamp behind the newest one is another
  sim's clock (a restarted sim), measured from there, at the last rate until a new one."""
from __future__ import annotations

from collections import deque


class ClockRate:
    def __init__(self, window_s: float, min_span_s: float = 0.1, stale_s: float = 0.05):
        self.window_s, self.min_span_s, self.stale_s = float(window_s), float(min_span_s), float(stale_s)
        self.samples: deque[tuple[float, float]] = deque()     # (arrival, stamp), oldest first
        self.rate: float | None = None                         # the latest measured, None before one
        self.stale_since: float | None = None                  # arrival of the first of a run of stale samples
        self.stale_samples = 0                                 # left out, in all

    def add(self, arrival_s: float, stamp_s: float) -> None:
        """A sample (module docstring): kept unless stale; the rate measured again."""
        arrival_s, stamp_s = float(arrival_s), float(stamp_s)
        if self.samples and stamp_s < self.samples[-1][1]:
            self.samples.clear()        # the clock went back: another sim's, measured from here
        clock = self.clock_at(arrival_s)
        if clock is not None and stamp_s < clock - self.stale_s * self.rate:
            if self.stale_since is None:
                self.stale_since = arrival_s
            if arrival_s - self.stale_since < self.window_s:
                self.stale_samples += 1
                return                  # else the clock itself is slower: measured from here on
        self.stale_since = None
        self.samples.append((arrival_s, stamp_s))
        while len(self.samples) >= 2 and self.samples[1][0] <= arrival_s - self.window_s:
            self.samples.popleft()
        (w0, c0), (w1, c1) = self.samples[0], self.samples[-1]
        if w1 - w0 >= self.min_span_s and c1 >= c0:
            self.rate = (c1 - c0) / (w1 - w0)

    def clock_at(self, arrival_s: float) -> float | None:
        """The remote clock at local time ``arrival_s`` (module docstring), None before a rate."""
        if self.rate is None or not self.samples:
            return None
        rate = self.rate
        # a copy first: another thread may add a sample meanwhile (the planner's intake)
        return max(c + (arrival_s - w) * rate for w, c in tuple(self.samples))
