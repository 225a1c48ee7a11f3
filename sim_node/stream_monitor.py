"""The setpoint stream against the sim's clock, one report period at a time: how far each
timed setpoint led the sim's plan time when it arrived, and the stream's and the sim's rates,
as the ``sim: stream`` diagnostic (no ROS here but the status levels)."""
from __future__ import annotations

import math
import time

from evtol_planner.ros.diagnostics import OK, WARN

STREAM_LEAD_WARN_S = 10.0   # a stream further ahead than its jitter buffer plus this (wall s) is reported


class StreamWindow:
    """What the setpoints of one report period said about the stream against the sim's clock:
    each one's lead on flight time when it arrived (plan time − the sim's plan time)."""

    def __init__(self, clock_s):
        self.wall0, self.clock0 = time.monotonic(), clock_s
        self.first = self.last = None          # (wall, plan time) of the period's first and last setpoints
        self.min_lead_s = self.max_lead_s = None
        self.rejections = []

    def rejected(self, reason):
        self.rejections.append(reason)

    def setpoint(self, wall, plan_time_s, lead_s):
        self.first = self.first or (wall, plan_time_s)
        self.last = (wall, plan_time_s)
        self.min_lead_s = lead_s if self.min_lead_s is None else min(self.min_lead_s, lead_s)
        self.max_lead_s = lead_s if self.max_lead_s is None else max(self.max_lead_s, lead_s)

    def stream_status(self, buffer_s, clock_s, rtf):
        """("stream", level, message, values): WARN when a setpoint arrived more than the jitter
        buffer after it was due (the stream lags: it is flown late), or more than the buffer plus
        STREAM_LEAD_WARN_S of wall time ahead (it leads: its setpoints pile up), naming both rates."""
        if self.first is None:
            return "stream", OK, "no timed setpoints in the last second", {}
        wall = time.monotonic()
        sim_rate = (clock_s - self.clock0) / max(wall - self.wall0, 1e-9)
        span = self.last[0] - self.first[0]
        stream_rate = (self.last[1] - self.first[1]) / span if span > 0.2 else float("nan")
        values = {"stream_rate": f"{stream_rate:.3f}", "sim_rate": f"{sim_rate:.3f}", "jitter_buffer_s": f"{buffer_s:.3f}",
                  "min_lead_s": f"{self.min_lead_s:.3f}", "max_lead_s": f"{self.max_lead_s:.3f}"}
        stream = "n/a" if math.isnan(stream_rate) else f"{stream_rate:.2f}"
        rates = (f"the stream runs at {stream} plan s per wall s, the sim at {sim_rate:.2f} sim s per wall s "
                 f"(real_time_factor {rtf:g})")
        if self.min_lead_s < -buffer_s:
            return ("stream", WARN, f"setpoint stream lags the sim's clock by {-self.min_lead_s:.2f} s, more than its "
                    f"{buffer_s:.2f} s jitter buffer: {rates}", values)
        if self.max_lead_s > buffer_s + STREAM_LEAD_WARN_S * rtf:
            return ("stream", WARN, f"setpoint stream leads the sim's clock by {self.max_lead_s:.2f} s, more than its "
                    f"{buffer_s:.2f} s jitter buffer and {STREAM_LEAD_WARN_S * rtf:.1f} s ({STREAM_LEAD_WARN_S:.0f} s "
                    f"of wall time): {rates}", values)
        return "stream", OK, "stream on the sim's clock", values
