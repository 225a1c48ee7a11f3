"""Electrical energy: the powertrain's equations by hand, and a plan that minimizes battery energy."""
import dataclasses
import math

import numpy as np
import pytest
from helpers import RESIM_TOL_COARSE

from evtol_planner.model.powertrain import Powertrain, battery_current_a, battery_power_w, bus_power_w

PACK = Powertrain(motor_efficiency=0.95, inverter_efficiency=0.98, battery_voltage_v=800.0,
                  battery_resistance_ohm=0.05)


def test_powertrain_by_hand():
    """P_shaft = 465.5 kW: P_bus = 465.5/(0.95·0.98) = 500 kW; I = (800 − √(800² − 4·0.05·5e5))/(2·0.05)
    = (800 − 734.8469)/0.1 = 651.531 A; P_battery = 800 I = 521.225 kW = P_bus + R I²."""
    assert bus_power_w(PACK, 465_500.0) == pytest.approx(500_000.0, rel=1e-12)
    current = battery_current_a(PACK, 500_000.0)
    assert current == pytest.approx((800 - math.sqrt(800**2 - 4 * 0.05 * 5e5)) / 0.1, rel=1e-12)
    assert current == pytest.approx(651.531, abs=1e-3)
    assert battery_power_w(PACK, 465_500.0) == pytest.approx(521_225.0, abs=1.0)
    # invariants: the terminal equation holds, losses are positive and grow with power
    p = np.linspace(0.0, 0.75 * PACK.max_bus_power_w, 50)
    i = battery_current_a(PACK, p)
    np.testing.assert_allclose(800 * i - 0.05 * i**2, p, rtol=1e-9, atol=1e-6)
    loss_share = np.diff(800 * i - p) / np.diff(p)
    assert np.all(loss_share > 0) and np.all(np.diff(loss_share) > 0)
    # beyond ¾·V²/(4R) = 2.4 MW the tangent there: I = V/(4R) + (2/V)(P − 2.4 MW), finite and
    # continuous in value and slope; at 2·V²/(4R) = 6.4 MW: 4000 + 0.0025·4e6 = 14000 A
    knee = 0.75 * PACK.max_bus_power_w
    assert knee == pytest.approx(2.4e6)
    assert battery_current_a(PACK, knee) == pytest.approx(800 / (4 * 0.05), rel=1e-12)
    assert battery_current_a(PACK, 2 * PACK.max_bus_power_w) == pytest.approx(14_000.0, rel=1e-12)
    h = 1e-3 * knee
    below = (battery_current_a(PACK, knee) - battery_current_a(PACK, knee - h)) / h
    above = (battery_current_a(PACK, knee + h) - battery_current_a(PACK, knee)) / h
    assert below == pytest.approx(2 / 800, rel=2e-3) and above == pytest.approx(2 / 800, rel=1e-9)


def test_a_bad_powertrain_names_the_field(default_aircraft):
    import yaml

    from evtol_planner.config import DEFAULT_CONFIG, ConfigError, aircraft_from_dict
    data = yaml.safe_load(DEFAULT_CONFIG.read_text())
    data["powertrain"]["motor_efficiency"] = 1.2
    with pytest.raises(ConfigError, match=r"powertrain: field 'motor_efficiency' = 1.2 is outside the allowed range \(0"):
        aircraft_from_dict(data, "cfg", DEFAULT_CONFIG.parent)
    data["powertrain"]["motor_efficiency"] = 0.95
    data["powertrain"]["battery"]["internal_resistance_ohm"] = -1
    with pytest.raises(ConfigError, match=r"battery: field 'internal_resistance_ohm'"):
        aircraft_from_dict(data, "cfg", DEFAULT_CONFIG.parent)


def test_the_plan_minimizes_battery_energy_and_reports_both(default_aircraft):
    """The default aircraft with its powertrain against the same aircraft without one (the
    paper's shaft-energy objective), 20 intervals: each optimum is the lower one in its own
    objective, with the other's controls flown through the full BEM (re-simulation), and
    each plan's reported energies agree with its re-simulation within 0.1 %."""
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.ocp.resimulate import resimulate, schedule_from_plan
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.request import PlanRequest

    electric = default_aircraft
    shaft = dataclasses.replace(default_aircraft, powertrain=None)
    req = PlanRequest(intervals=20)
    flown = {}
    for name, ac in (("electric", electric), ("shaft", shaft)):
        sol = ProblemCache(ac).solve(req)
        assert sol.success, sol.attempts
        plan = plan_from_solution(sol, ac)
        assert plan.objective == ("electrical_energy_j" if name == "electric" else "energy_j")
        # fly either plan's controls on the aircraft with the powertrain: both energies measured
        resim = resimulate(electric, schedule_from_plan(plan), plan.duration_s, sol.states[0], **RESIM_TOL_COARSE)
        flown[name] = resim
        assert resim["energy_j"] == pytest.approx(plan.energy_j, rel=1e-3)
        if name == "electric":
            assert resim["electrical_energy_j"] == pytest.approx(plan.electrical_energy_j, rel=1e-3)
            assert 0 < plan.electrical_efficiency < plan.efficiency
        else:
            assert plan.electrical_energy_j is None and plan.electrical_efficiency is None
    print({k: (v["energy_j"], v["electrical_energy_j"]) for k, v in flown.items()})
    assert flown["electric"]["electrical_energy_j"] < flown["shaft"]["electrical_energy_j"]
    assert flown["shaft"]["energy_j"] < flown["electric"]["energy_j"]
