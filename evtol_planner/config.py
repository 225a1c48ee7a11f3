"""YAML configuration → typed, validated model objects. Every error names the file, the field
and the allowed range."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from .model.aircraft import Aircraft, Limits, Mission
from .model.airfoil import AnalyticPolar, PolarTableError, TablePolar, load_polar_file
from .model.bem import Rotor, cosine_stations
from .model.pitch import Balance, Tail
from .model.powertrain import Powertrain
from .model.wing import Wing
from .request import CONTROL_POINTS_RANGE

CONFIG_DIR = Path(__file__).parent / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "lift_plus_cruise.yaml"
PAPER_CODE_CONFIG = CONFIG_DIR / "lift_plus_cruise_paper_code.yaml"


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""


class _Section:
    def __init__(self, data, where: str):
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        self.data, self.where = data, where

    def _get(self, key, default):
        if key not in self.data:
            if default is _REQUIRED:
                raise ConfigError(f"{self.where}: missing field '{key}'")
            return default
        return self.data[key]

    def number(self, key, lo=-math.inf, hi=math.inf, default=None, lo_open=False):
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{self.where}: field '{key}' must be a number, got {value!r}")
        value = float(value)
        below = value <= lo if lo_open else value < lo
        if not math.isfinite(value) or below or value > hi:
            bracket = "(" if lo_open else "["
            raise ConfigError(f"{self.where}: field '{key}' = {value!r} is outside the allowed range {bracket}{lo}, {hi}]")
        return value

    def integer(self, key, lo, hi, default=None):
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{self.where}: field '{key}' must be an integer, got {value!r}")
        if not lo <= value <= hi:
            raise ConfigError(f"{self.where}: field '{key}' = {value} is outside the allowed range [{lo}, {hi}]")
        return value

    def numbers(self, key, lo=-math.inf, hi=math.inf):
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{self.where}: field '{key}' must be a non-empty list of numbers")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)) or not lo <= v <= hi:
                raise ConfigError(f"{self.where}: field '{key}[{i}]' = {v!r} must be a finite number in [{lo}, {hi}]")
            out.append(float(v))
        return np.array(out)

    def choice(self, key, choices, default):
        value = self._get(key, default)
        if value not in choices:
            raise ConfigError(f"{self.where}: field '{key}' = {value!r} must be one of {list(choices)}")
        return value

    def section(self, key):
        return _Section(self._get(key, _REQUIRED), f"{self.where}.{key}")


_REQUIRED = object()


def _airfoil(sec: _Section, base_dir: Path):
    kind = sec.choice("type", ("analytic", "table", "table_file"), _REQUIRED)
    try:
        if kind == "analytic":
            return AnalyticPolar(sec.number("cl0", default=0.0), sec.number("cl_alpha_per_rad", 0, 20, default=2 * math.pi),
                                 sec.number("cd0", 0, 1, default=0.005), sec.number("cd1_per_rad", -1, 1, default=0.0),
                                 sec.number("cd2_per_rad2", 0, 10, default=0.5))
        if kind == "table":
            return TablePolar(np.radians(sec.numbers("alpha_deg", -180, 180)), sec.numbers("cl", -5, 5),
                              sec.numbers("cd", 0, 5), source=sec.where)
        path = Path(str(sec._get("path", _REQUIRED)))
        if not path.is_absolute():
            path = base_dir / path
        if not path.exists():
            raise ConfigError(f"{sec.where}: field 'path' = {str(path)!r} does not exist")
        return load_polar_file(path)
    except PolarTableError as exc:
        raise ConfigError(f"{sec.where}: {exc}") from exc


def rotor_from_dict(data, where: str, base_dir: Path) -> Rotor:
    sec = _Section(data, where)
    blades = sec.integer("blades", 1, 20)
    radius = sec.number("radius_m", 0, 20, lo_open=True)
    hub = sec.number("hub_radius_m", 0, radius, lo_open=True)
    if hub >= radius:
        raise ConfigError(f"{where}: field 'hub_radius_m' = {hub} must be < radius_m = {radius}")
    if "r_m" in sec.data:
        r = sec.numbers("r_m", 0, radius)
        chord = sec.numbers("chord_m", 0, 10)
        twist = sec.numbers("twist_deg", -90, 90)
        if not len(r) == len(chord) == len(twist):
            raise ConfigError(f"{where}: r_m, chord_m and twist_deg must have equal lengths "
                              f"(got {len(r)}, {len(chord)}, {len(twist)})")
        if np.any(np.diff(r) <= 0):
            raise ConfigError(f"{where}: field 'r_m' must be strictly increasing")
        if r[0] < hub * (1.0 - 1e-9):
            raise ConfigError(f"{where}: field 'r_m' starts at {r[0]}, inside the hub: allowed range "
                              f"[hub_radius_m = {hub}, radius_m = {radius}]")
        if "resample_stations" in sec.data:
            # Measured geometries come at coarse stations (UIUC: every 0.05 R); the trapezoid
            # with zero tip load then under-integrates the tip region, so loads need more
            # stations than the geometry has. Chord and twist are linear between the given ones.
            n = sec.integer("resample_stations", 3, 2000)
            fine = np.linspace(r[0], r[-1], n)
            chord, twist, r = np.interp(fine, r, chord), np.interp(fine, r, twist), fine
    else:
        n = sec.integer("num_stations", 3, 200)
        chord_ends = sec.numbers("chord_m", 0, 10)
        twist_ends = sec.numbers("twist_deg", -90, 90)
        if len(chord_ends) != 2 or len(twist_ends) != 2:
            raise ConfigError(f"{where}: with 'num_stations', 'chord_m' and 'twist_deg' are [root, tip] pairs")
        spacing = sec.choice("spacing", ("uniform", "cosine"), "uniform")
        r = cosine_stations(hub, radius, n) if spacing == "cosine" else np.linspace(hub, radius, n)
        fraction = (r - hub) / (radius - hub)           # chord and twist linear from root to tip
        chord = chord_ends[0] + (chord_ends[1] - chord_ends[0]) * fraction
        twist = twist_ends[0] + (twist_ends[1] - twist_ends[0]) * fraction
    if len(r) < 3:
        raise ConfigError(f"{where}: at least 3 stations are needed, got {len(r)}")
    if np.any(chord <= 0):
        raise ConfigError(f"{where}: field 'chord_m' must be > 0 at every station")
    integration = sec.choice("integration", ("trapezoid", "cosine", "rectangle"), "trapezoid")
    if integration == "rectangle" and not np.allclose(np.diff(r), r[1] - r[0]):
        raise ConfigError(f"{where}: integration 'rectangle' needs uniformly spaced r_m")
    return Rotor(blades, radius, hub, r, chord, np.radians(twist), _airfoil(sec.section("airfoil"), base_dir),
                 tip_loss=sec.choice("tip_loss", ("prandtl", "none"), "prandtl") == "prandtl",
                 hub_loss=sec.choice("hub_loss", ("prandtl", "none"), "prandtl") == "prandtl",
                 integration=integration)


def load_rotor(path) -> Rotor:
    path = Path(path)
    return rotor_from_dict(_read_yaml(path), str(path), path.parent)


def _read_yaml(path: Path):
    if not path.exists():
        raise ConfigError(f"{path}: file not found")
    try:
        with open(path) as fh:
            return yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc


def _wing(sec: _Section) -> Wing:
    """A lifting surface (the wing, or the tail's): eqs 8–13's constants."""
    return Wing(sec.number("area_m2", 0, 1000, lo_open=True), sec.number("aspect_ratio", 0, 100, lo_open=True),
                sec.number("oswald_efficiency", 0, 1, lo_open=True), sec.number("zero_lift_drag_coefficient", 0, 1),
                sec.number("lift_slope_per_rad", 0, 20), sec.number("incidence_rad", -0.5, 0.5))


def _position(sec: _Section, key):
    values = sec.numbers(key, -100, 100)
    if len(values) != 2:
        raise ConfigError(f"{sec.where}: field '{key}' must be [x, z] (m, body axes from the CG: x forward, z down)")
    return float(values[0]), float(values[1])


def _balance(top: _Section):
    """The optional ``balance`` section (model/pitch.py); None without it (M_a = 0)."""
    if "balance" not in top.data:
        return None
    sec = top.section("balance")
    tail = None
    if "tail" in sec.data:
        t = sec.section("tail")
        tail = Tail(_wing(t), _position(t, "position_m"), t.number("elevator_effectiveness", 0, 1),
                    t.number("elevator_limit_rad", 0, 1.0, lo_open=True),
                    t.number("downwash_per_lift_coefficient", 0, 1),
                    t.number("elevator_rate_limit_rad_s", 0, 20, lo_open=True, default=1.0))
    return Balance(_position(sec, "wing_position_m"), sec.number("wing_mean_chord_m", 0, 50, lo_open=True),
                   sec.number("wing_pitching_moment_coefficient", -1, 1), _position(sec, "cruise_rotor_position_m"),
                   tail)


def _powertrain(top: _Section):
    """The optional ``powertrain`` section (model/powertrain.py); None without it (the plan
    minimizes shaft energy, the paper's objective)."""
    if "powertrain" not in top.data:
        return None
    sec = top.section("powertrain")
    battery = sec.section("battery")
    return Powertrain(sec.number("motor_efficiency", 0, 1, lo_open=True),
                      sec.number("inverter_efficiency", 0, 1, lo_open=True),
                      battery.number("open_circuit_voltage_v", 0, 5000, lo_open=True),
                      battery.number("internal_resistance_ohm", 0, 100, lo_open=True), source=sec.where)


def aircraft_from_dict(data, where: str, base_dir: Path) -> Aircraft:
    top = _Section(data, where)
    wing = top.section("wing")
    limits = top.section("limits")
    mission = top.section("mission")
    return Aircraft(
        name=str(top._get("name", Path(where).stem)),
        mass_kg=top.number("mass_kg", 0, 1e5, lo_open=True),
        pitch_inertia_kg_m2=top.number("pitch_inertia_kg_m2", 0, 1e7, lo_open=True),
        gravity_m_s2=top.number("gravity_m_s2", 0, 30, lo_open=True, default=9.81),
        wing=_wing(wing),
        lift_rotor=rotor_from_dict(top._get("lift_rotor", _REQUIRED), f"{where}.lift_rotor", base_dir),
        cruise_rotor=rotor_from_dict(top._get("cruise_rotor", _REQUIRED), f"{where}.cruise_rotor", base_dir),
        lift_rotors_per_group=top.integer("lift_rotors_per_group", 1, 16),
        front_arm_m=top.number("front_arm_m", 0, 50),
        rear_arm_m=top.number("rear_arm_m", 0, 50),
        limits=Limits(limits.number("lift_power_max_w", 0, 1e8, lo_open=True),
                      limits.number("cruise_power_max_w", 0, 1e8, lo_open=True),
                      limits.number("pitch_max_rad", 0, 1.5, lo_open=True),
                      limits.number("rotor_speed_max_rad_s", 0, 1e4, lo_open=True, default=400.0)),
        mission=Mission(mission.number("initial_speed_m_s", 0, 10, lo_open=True),
                        mission.number("altitude_m", 0, 11000),
                        mission.number("final_speed_m_s", 0, 200, lo_open=True),
                        mission.number("altitude_band_m", 0, 1000, lo_open=True, default=0.3),
                        mission.integer("control_points", *CONTROL_POINTS_RANGE, default=8)),
        source=where,
        balance=_balance(top),
        powertrain=_powertrain(top),
        rotor_flow=top.choice("rotor_flow", ("axial", "edgewise"), "axial"),
    )


BASE_DEPTH_MAX = 4     # a config's ``base`` chain, at most


def _absolute_paths(data, folder: Path):
    """``data`` with every relative ``path`` string made absolute against ``folder`` (the file
    that names it), so that a config's base keeps its own files."""
    if isinstance(data, dict):
        return {k: (str(folder / v) if k == "path" and isinstance(v, str) and not Path(v).is_absolute()
                    else _absolute_paths(v, folder)) for k, v in data.items()}
    if isinstance(data, list):
        return [_absolute_paths(v, folder) for v in data]
    return data


def read_config(path: Path, depth: int = 0) -> dict:
    """The YAML mapping at ``path``; with a top-level ``base`` (a config file, relative to this
    one), the base's mapping with this file's top-level fields in place of its own (e.g. the
    default aircraft with ``rotor_flow: edgewise``: lift_plus_cruise_edgewise.yaml)."""
    data = _read_yaml(path)
    if not isinstance(data, dict) or "base" not in data:
        return data
    base = data["base"]
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{path}: field 'base' must be the path of a config file, got {base!r}")
    if depth >= BASE_DEPTH_MAX:
        raise ConfigError(f"{path}: field 'base' chains more than {BASE_DEPTH_MAX} files (a cycle?)")
    base_path = (path.parent / base).resolve()
    inherited = read_config(base_path, depth + 1)
    if not isinstance(inherited, dict):
        raise ConfigError(f"{path}: field 'base' = {base!r}: {base_path} is not a config mapping")
    own = {k: v for k, v in data.items() if k != "base"}
    return {**_absolute_paths(inherited, base_path.parent), **own}


def load_aircraft(path=None) -> Aircraft:
    path = Path(path) if path else DEFAULT_CONFIG
    return aircraft_from_dict(read_config(path), str(path), path.parent)
