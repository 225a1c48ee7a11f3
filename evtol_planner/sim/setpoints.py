"""What a setpoint may carry (the validation that names the field and its range) and when it
is flown (SetpointSchedule): the sim node's side of planner/rotor_setpoints, no ROS here."""
from __future__ import annotations

import math

import numpy as np

from evtol_planner.model.pitch import elevator_limit_rad, tail_of

PITCH_REF_LIMIT_RAD = math.pi / 2       # |θ_ref| a setpoint's pitch reference may carry
PITCH_RATE_REF_LIMIT_RAD_S = math.pi    # |q_ref|


class SetpointError(ValueError):
    pass


def validate_setpoint(speeds_rad_s, max_rad_s: float):
    """Rejects NaN/inf, negative or absurd rotor speeds, naming the rotor and the range."""
    names = ("lift_front_rad_s", "lift_rear_rad_s", "cruise_rad_s")
    for name, value in zip(names, speeds_rad_s):
        if not math.isfinite(value):
            raise SetpointError(f"field '{name}' = {value!r} is not finite; allowed range [0, {max_rad_s}]")
        if value < 0 or value > max_rad_s:
            raise SetpointError(f"field '{name}' = {value!r} is outside the allowed range [0, {max_rad_s}]")
    return np.array(speeds_rad_s, dtype=float)


def validate_elevator(elevator_rad, aircraft) -> float:
    """Rejects a non-finite elevator or one beyond the tail's ±limit; an aircraft without a
    tail accepts only 0 (old setpoint streams carry no elevator: 0)."""
    limit = elevator_limit_rad(aircraft)
    value = float(elevator_rad)
    if not abs(value) <= limit:
        why = "" if limit else f" ('{aircraft.name}' has no tail)"
        raise SetpointError(f"field 'elevator_rad' = {elevator_rad!r} is outside the allowed range "
                            f"[{-limit}, {limit}]{why}")
    return value


def validate_pitch_reference(pitch_hold: bool, pitch_ref_rad, pitch_rate_ref_rad_s, aircraft) -> tuple:
    """(θ_ref, q_ref) of a setpoint with ``pitch_hold``, (NaN, NaN) without: rejects a pitch
    hold for an aircraft without a tail and a reference that is not finite or beyond
    ±PITCH_REF_LIMIT_RAD, ±PITCH_RATE_REF_LIMIT_RAD_S."""
    if not pitch_hold:
        return math.nan, math.nan
    if tail_of(aircraft) is None:
        raise SetpointError(f"field 'pitch_hold' = True needs a tail ('{aircraft.name}' has none); allowed: False")
    for name, value, limit in (("pitch_ref_rad", pitch_ref_rad, PITCH_REF_LIMIT_RAD),
                               ("pitch_rate_ref_rad_s", pitch_rate_ref_rad_s, PITCH_RATE_REF_LIMIT_RAD_S)):
        if not abs(float(value)) <= limit:
            raise SetpointError(f"field '{name}' = {value!r} is outside the allowed range [{-limit:.4f}, {limit:.4f}]")
    return float(pitch_ref_rad), float(pitch_rate_ref_rad_s)


class SetpointSchedule:
    """Setpoints applied at their plan time, not at their arrival: the first setpoint of a
    stream (or one whose plan time goes backwards: a new stream) anchors plan time 0 to the
    current sim time, and drops what the stream before it had queued; each later one is applied
    once sim time reaches anchor + plan time. A
    wall-clock delay or jitter in delivery therefore does not shift the controls in sim time
    (10 ms of shift moves the final altitude of the nominal transition by ~3 m open loop).
    Between two scheduled setpoints the speeds are interpolated linearly."""

    def __init__(self, maxlen=100_000):
        from collections import deque

        self._queue = deque(maxlen=maxlen)
        self._anchor_s = None
        self._last_plan_time_s = None
        self._current = None          # (sim time, speeds) of the last setpoint that fell due

    def push(self, plan_time_s: float, speeds, sim_time_s: float):
        if plan_time_s < 0:                      # unscheduled: due now
            self._queue.append((sim_time_s, speeds))
            return
        if self._anchor_s is None or plan_time_s < self._last_plan_time_s:
            self._anchor_s = sim_time_s - plan_time_s
            self._queue.clear()                  # the stream it replaces: not flown any further
        self._last_plan_time_s = plan_time_s
        self._queue.append((self._anchor_s + plan_time_s, speeds))

    def due(self, sim_time_s: float):
        """The speeds to fly at ``sim_time_s``: linear between the last due setpoint and the next
        queued one (the stream samples smooth splines; holding each sample would act like half
        a sample period of delay), the last one when none is queued, None before the first."""
        while self._queue and self._queue[0][0] <= sim_time_s + 1e-9:
            self._current = self._queue.popleft()
        if self._current is None:
            return None
        t0, v0 = self._current
        if not self._queue:
            return v0
        t1, v1 = self._queue[0]
        w = 0.0 if t1 <= t0 else min(max((sim_time_s - t0) / (t1 - t0), 0.0), 1.0)
        return np.asarray(v0) + w * (np.asarray(v1) - np.asarray(v0))

    @property
    def pending(self) -> bool:
        """Setpoints queued that are not due yet (the sim is not holding the last one)."""
        return bool(self._queue)

    @property
    def anchor_s(self):
        """Sim time of the stream's plan time 0 (None before a stream)."""
        return self._anchor_s

    def clear(self):
        self._queue.clear()
        self._anchor_s = self._last_plan_time_s = self._current = None
