"""Electrical powertrain: from the rotors' shaft power to the power drawn from the battery.

    P_bus = P_shaft / (η_motor η_inverter)                 (every rotor's motor and inverter)
    P_bus = V_oc I − R I²   ⇒   I = (V_oc − √(V_oc² − 4 R P_bus)) / (2R)
    P_battery = V_oc I = P_bus + R I²                      (the internal-resistance loss R I²)

A battery of open-circuit voltage V_oc and internal resistance R (the Rint equivalent circuit)
delivers at most V_oc²/(4R) to its terminals; the root above is the branch with the smaller
current, the one a pack is run on (continued on its tangent beyond ¾ of that maximum,
``battery_current_a``). The energy the plan minimizes with a powertrain is
∫ P_battery dt, the chemical energy taken from the pack. Efficiencies are constants; a
negative shaft power (a windmilling rotor) is returned at the same efficiencies (regeneration
at η, not modelled separately: the transitions here draw power at every instant).
"""
from __future__ import annotations

from dataclasses import dataclass

from .backend import NUMPY

KNEE_FRACTION = 0.75      # of V_oc²/(4R): where the current's root gives way to its tangent


@dataclass(frozen=True)
class Powertrain:
    motor_efficiency: float            # shaft power / motor electrical input
    inverter_efficiency: float         # motor input / DC bus power
    battery_voltage_v: float           # open-circuit voltage V_oc of the pack
    battery_resistance_ohm: float      # internal resistance R of the pack
    source: str = ""

    @property
    def max_bus_power_w(self) -> float:
        """V_oc²/(4R): the most the pack delivers to its terminals (at I = V_oc/(2R))."""
        return self.battery_voltage_v**2 / (4.0 * self.battery_resistance_ohm)


def bus_power_w(powertrain: Powertrain, shaft_power_w):
    """P_bus = P_shaft/(η_motor η_inverter): the DC power the inverters draw."""
    return shaft_power_w / (powertrain.motor_efficiency * powertrain.inverter_efficiency)


def battery_current_a(powertrain: Powertrain, bus_power_w, ops=NUMPY):
    """I = (V_oc − √(V_oc² − 4R P_bus))/(2R), written as 2P_bus/(V_oc + √(V_oc² − 4R P_bus)) (the
    same root, without the cancellation at small P_bus), up to the knee P_k = ¾·V_oc²/(4R).
    Beyond the knee it continues on its tangent, I = V_oc/(4R) + (2/V_oc)(P_bus − P_k) (at P_k
    the root is V_oc/(4R) and dI/dP = 1/√(V_oc² − 4R P_k) = 2/V_oc), so I and dI/dP stay finite
    and continuous for every power an optimizer's iterate may pass through; the exact root's
    slope is infinite at V_oc²/(4R). A plan that ends beyond the knee runs the pack past ¾ of
    its maximum power, where the tangent underestimates the loss."""
    v, r = powertrain.battery_voltage_v, powertrain.battery_resistance_ohm
    knee = KNEE_FRACTION * powertrain.max_bus_power_w
    power = ops.fmin(bus_power_w, knee)
    exact = 2.0 * power / (v + ops.sqrt(v * v - 4.0 * r * power))
    return exact + (2.0 / v) * ops.fmax(bus_power_w - knee, 0.0)


def battery_power_w(powertrain: Powertrain, shaft_power_w, ops=NUMPY):
    """P_battery = V_oc·I: the power taken from the pack for a total shaft power."""
    return powertrain.battery_voltage_v * battery_current_a(powertrain, bus_power_w(powertrain, shaft_power_w), ops)
