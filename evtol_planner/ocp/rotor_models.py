"""How the NLP evaluates the rotors: the rotor map (model/rotor_map.py), the BEM reduced
exactly to c_T(ψ), c_Q(ψ) per rotor geometry and radius. The NLP has no inflow variables; the
simulator and every re-simulation still solve the full BEM at every station."""
from __future__ import annotations

from ..model.rotor_map import rotor_map
from ..model.symbolic import map_node_function


class RotorMapModel:
    """The map node of one aircraft at its own rotor radii: the maps' splines are called in
    the NLP's graph, so a problem is built per radius pair (ProblemCache keys on the
    diameters)."""

    name = "map"

    def __init__(self, aircraft):
        self.aircraft = aircraft
        lift = rotor_map(aircraft.lift_rotor)
        self.maps = (lift, lift, rotor_map(aircraft.cruise_rotor))   # front, rear, cruise
        self.node = map_node_function(aircraft, self.maps)

    @property
    def radii_m(self) -> tuple:
        """(lift, cruise) tip radii the maps belong to."""
        return self.aircraft.lift_rotor.radius_m, self.aircraft.cruise_rotor.radius_m
