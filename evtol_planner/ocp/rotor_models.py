"""How the NLP evaluates the rotors: the rotor map (model/rotor_map.py), the BEM reduced
exactly to c_T(ψ), c_Q(ψ) per rotor geometry and radius, or in edgewise flow its 2-D map over
(ψ, χ) with the H-force (model/rotor_map_2d.py). The NLP has no inflow variables; the
simulator and every re-simulation still solve the full BEM at every station."""
from __future__ import annotations

import casadi as ca

from ..compiled import compiled
from ..model.rotor_map import rotor_map
from ..model.rotor_map_2d import edgewise_rotor_map
from ..model.symbolic import map_data_function, map_data_rows, map_node_function


class RotorMapModel:
    """The map node of one aircraft at its own rotor radii (ProblemCache builds a problem per
    diameter pair): ``node`` takes the maps as point data, which ``data`` (compiled C)
    computes from a point's state and rotor speeds; ``spline_node`` calls the splines in its
    graph (the paper's march)."""

    name = "map"

    def __init__(self, aircraft):
        self.aircraft = aircraft
        edgewise = aircraft.rotor_flow == "edgewise"
        make = edgewise_rotor_map if edgewise else rotor_map
        lift = make(aircraft.lift_rotor)
        self.maps = (lift, lift, make(aircraft.cruise_rotor))   # front, rear, cruise
        self.node = map_node_function(aircraft)
        self.spline_node = map_node_function(aircraft, self.maps)
        data = map_data_function(self.maps, edgewise)
        self.data = compiled([data, *_held_derivatives(data)], "map_data_2d" if edgewise else "map_data")[0]
        self.data_rows = map_data_rows(aircraft) * 3

    @property
    def radii_m(self) -> tuple:
        """(lift, cruise) tip radii the maps belong to."""
        return self.aircraft.lift_rotor.radius_m, self.aircraft.cruise_rotor.radius_m


def _held_derivatives(fn):
    """Zero forward and reverse derivatives of ``fn`` under the names a compiled library's
    External looks up (fwd1_, adj1_): its outputs are held constant when differentiating."""
    out = []
    for prefix, derivative in (("fwd1_", fn.forward(1)), ("adj1_", fn.reverse(1))):
        args = [ca.SX.sym(f"a{i}", derivative.sparsity_in(i)) for i in range(derivative.n_in())]
        zeros = [ca.SX.zeros(derivative.sparsity_out(i).shape) for i in range(derivative.n_out())]
        out.append(ca.Function(prefix + fn.name(), args, zeros))
    return out
