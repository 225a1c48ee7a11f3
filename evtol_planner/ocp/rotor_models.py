"""How the NLP evaluates the rotors: the rotor map (model/rotor_map.py), the BEM reduced
exactly to c_T(ψ), c_Q(ψ) per rotor geometry and radius. The NLP has no inflow variables; the
simulator and every re-simulation still solve the full BEM at every station."""
from __future__ import annotations

import numpy as np

from ..model.rotor_map import rotor_map
from ..model.symbolic import MAP_DATA_ROWS, map_node_function, map_point_data
from .layout import Layout


class RotorMapModel:
    """The map node of one aircraft, its maps per radius pair, and the map data at an iterate."""

    name = "map"

    def __init__(self, aircraft, layout: Layout):
        self.aircraft, self.layout = aircraft, layout
        self.node = map_node_function(aircraft)       # takes the map data q
        self.data_rows = MAP_DATA_ROWS * 3
        self._maps = {}
        self._memo = (None, None)

    def maps(self, parameters):
        """The three rotors' maps (front, rear, cruise) at the radii in the NLP parameters
        p = [mass, R_lift, R_cruise, …]."""
        key = (float(parameters[1]), float(parameters[2]))
        if key not in self._maps:
            lift = rotor_map(self.aircraft.lift_rotor, key[0])
            self._maps[key] = (lift, lift, rotor_map(self.aircraft.cruise_rotor, key[1]))
        return self._maps[key]

    def point_data(self, z, p) -> np.ndarray:
        """The node's q at every point of the iterate z (MAP_DATA_ROWS·3 × M), memoized on
        (z, p): the values and the derivative functions ask for it at the same iterate."""
        z, p = np.asarray(z, dtype=float).ravel(), np.asarray(p, dtype=float).ravel()
        key = z.tobytes() + p.tobytes()
        if self._memo[0] != key:
            v = self.layout.split(z)
            self._memo = (key, map_point_data(self.maps(p), (p[1], p[1], p[2]), v["states"].T, v["rotor_speeds"]))
        return self._memo[1]

    def spline_node(self, parameters):
        """The map node calling the maps' splines themselves, for the radii in ``parameters``
        (no q: one symbolic graph, the paper's march)."""
        return map_node_function(self.aircraft, maps=self.maps(parameters))
