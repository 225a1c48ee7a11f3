"""The simulated world's disturbances, set by parameters or the sim/set_disturbance service:
steady wind, a 1-cosine gust, Dryden turbulence (MIL-HDBK-1797) and model mismatch. Each step
asks for its Environment (evtol_planner.model.environment) at its start time."""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from evtol_planner.model.environment import FACTOR_RANGE, Environment
from evtol_planner.model.wind import W20_M_S, DrydenTurbulence, dryden_low_altitude_scales, one_minus_cosine_gust_m_s

GUST_DIRECTIONS = ("vertical", "horizontal")
TURBULENCE = ("none", *W20_M_S)
WIND_LIMIT_M_S = 20.0
GUST_LIMIT_M_S = 15.0


class DisturbanceError(ValueError):
    pass


def _finite(name, value, lo, hi):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        raise DisturbanceError(f"field '{name}' = {value!r} is outside the allowed range [{lo}, {hi}]")


@dataclass(frozen=True)
class Disturbance:
    """``wind_x_m_s`` blows along the flight direction (a headwind is negative), ``wind_h_m_s``
    up. The gust is vertical (up positive) or horizontal (a head gust: against the flight
    direction), starting ``gust_start_s`` after the sim's start or reset and lasting
    ``gust_length_s``. Turbulence needs a seed."""

    wind_x_m_s: float = 0.0
    wind_h_m_s: float = 0.0
    gust_m_s: float = 0.0
    gust_direction: str = "vertical"
    gust_start_s: float = 0.0
    gust_length_s: float = 2.0
    turbulence: str = "none"
    seed: int = -1
    turbulence_airspeed_m_s: float = 25.0      # the Dryden filters' speed V (the transition's mean)
    mass_factor: float = 1.0
    thrust_factor: tuple = field(default=(1.0, 1.0, 1.0))
    power_factor: tuple = field(default=(1.0, 1.0, 1.0))

    def __post_init__(self):
        _finite("wind_x_m_s", self.wind_x_m_s, -WIND_LIMIT_M_S, WIND_LIMIT_M_S)
        _finite("wind_h_m_s", self.wind_h_m_s, -WIND_LIMIT_M_S, WIND_LIMIT_M_S)
        _finite("gust_m_s", self.gust_m_s, -GUST_LIMIT_M_S, GUST_LIMIT_M_S)
        if self.gust_direction not in GUST_DIRECTIONS:
            raise DisturbanceError(f"field 'gust_direction' = {self.gust_direction!r} is not one of {list(GUST_DIRECTIONS)}")
        _finite("gust_start_s", self.gust_start_s, 0.0, 3600.0)
        _finite("gust_length_s", self.gust_length_s, 0.05, 60.0)
        if self.turbulence not in TURBULENCE:
            raise DisturbanceError(f"field 'turbulence' = {self.turbulence!r} is not one of {list(TURBULENCE)}")
        _finite("turbulence_airspeed_m_s", self.turbulence_airspeed_m_s, 5.0, 100.0)
        if self.turbulence != "none" and not (isinstance(self.seed, int) and 0 <= self.seed < 2**31):
            raise DisturbanceError(f"field 'seed' = {self.seed!r} is outside the allowed range [0, 2147483647]: "
                                   "turbulence needs a seed")
        lo, hi = FACTOR_RANGE
        _finite("mass_factor", self.mass_factor, lo, hi)
        for name in ("thrust_factor", "power_factor"):
            values = tuple(getattr(self, name))
            if len(values) != 3:
                raise DisturbanceError(f"field '{name}' = {values!r} needs 3 values (front, rear, cruise)")
            for v in values:
                _finite(name, v, lo, hi)
            object.__setattr__(self, name, tuple(float(v) for v in values))

    @property
    def is_still_air_nominal(self) -> bool:
        return self == Disturbance()

    def to_dict(self) -> dict:
        out = asdict(self)
        out["thrust_factor"], out["power_factor"] = list(self.thrust_factor), list(self.power_factor)
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, values: dict) -> "Disturbance":
        unknown = set(values) - set(cls.__dataclass_fields__)
        if unknown:
            raise DisturbanceError(f"unknown disturbance field(s) {sorted(unknown)}; allowed: "
                                   f"{sorted(cls.__dataclass_fields__)}")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()})


class DisturbanceField:
    """A Disturbance over time: the wind (steady + gust + turbulence) and the mismatch at each
    step's start. Turbulence advances step by step through its forming filters at the constant
    speed ``turbulence_airspeed_m_s``: a function of time and seed alone, so a seed gives the
    same gust history however the steps are batched (ROS node, fast mode)."""

    def __init__(self, disturbance: Disturbance, step_s: float, altitude_m: float):
        self.disturbance = disturbance
        self.step_s = step_s
        d = disturbance
        self.turbulence = (None if d.turbulence == "none"
                           else DrydenTurbulence(dryden_low_altitude_scales(altitude_m, d.turbulence), d.seed))
        self._base = Environment(mass_factor=d.mass_factor, thrust_factor=d.thrust_factor,
                                 power_factor=d.power_factor).vector()
        self.last_wind_m_s = (d.wind_x_m_s, d.wind_h_m_s)

    @property
    def active(self) -> bool:
        return not self.disturbance.is_still_air_nominal

    def wind_m_s(self, time_s):
        """(W_x, W_h) at ``time_s`` (an array of consecutive step times), advancing turbulence."""
        d = self.disturbance
        t = np.atleast_1d(np.asarray(time_s, dtype=float))
        wx = np.full(t.shape, d.wind_x_m_s)
        wh = np.full(t.shape, d.wind_h_m_s)
        if d.gust_m_s:
            g = one_minus_cosine_gust_m_s(t, d.gust_m_s, d.gust_start_s, d.gust_length_s)
            if d.gust_direction == "vertical":
                wh = wh + g
            else:
                wx = wx - g                      # a head gust
        if self.turbulence is not None:
            for k in range(t.size):
                ug, wg = self.turbulence.step(self.step_s, d.turbulence_airspeed_m_s)
                wx[k] += ug                      # u_g along the flight direction, as W_x
                wh[k] += wg
        self.last_wind_m_s = (float(wx[-1]), float(wh[-1]))
        return wx, wh

    def snapshot(self):
        """The turbulence state (None without turbulence), for ``restore``."""
        tb = self.turbulence
        return None if tb is None else (tb.rng.bit_generator.state, tb.u, None if tb.xw is None else tb.xw.copy())

    def restore(self, snapshot, time_s, steps: int):
        """Back to ``snapshot``, then ``steps`` steps from ``time_s`` advanced again (the steps
        a batch kept): the steps it dropped get the same turbulence when they are redone."""
        if snapshot is None:
            return
        tb = self.turbulence
        tb.rng.bit_generator.state, tb.u, tb.xw = snapshot[0], snapshot[1], None if snapshot[2] is None else snapshot[2].copy()
        if steps:
            self.wind_m_s(time_s + self.step_s * np.arange(steps))

    def environments(self, time_s) -> np.ndarray:
        """(9 × n) kernel inputs for steps starting at ``time_s``."""
        wx, wh = self.wind_m_s(time_s)
        env = np.repeat(self._base[:, None], wx.size, axis=1)
        env[0], env[1] = wx, wh
        return env
