"""Built problems by structure, so that repeated requests only solve, each warm-started from
the last optimum of its structure."""
from __future__ import annotations

import threading

from ..request import PlanRequest, resolve_request
from .problem import Solution, TransitionProblem


class ProblemCache:
    """Thread-safe: a problem is built once per key."""

    def __init__(self, aircraft, **problem_options):
        self.aircraft = aircraft
        self.problem_options = problem_options    # TransitionProblem's keyword arguments
        self._problems, self._last_z = {}, {}
        self._lock = threading.Lock()

    @staticmethod
    def key(req: PlanRequest) -> tuple:
        """One problem per (N, transcription, intervals, rotor diameters): a problem's graph
        holds the rotor maps of one diameter pair."""
        return (req.num_control_points, req.transcription, req.intervals,
                req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)

    def get(self, req: PlanRequest) -> TransitionProblem:
        key = self.key(req)
        with self._lock:
            if key not in self._problems:
                aircraft = self.aircraft.with_changes(None, req.lift_rotor_diameter_m, req.cruise_rotor_diameter_m)
                self._problems[key] = TransitionProblem(aircraft, *key[:3], **self.problem_options)
            return self._problems[key]

    def solve(self, request: PlanRequest, warm_start=True, on_progress=None, should_stop=None) -> Solution:
        req = resolve_request(request, self.aircraft)
        key = self.key(req)
        solution = self.get(req).solve(req, initial_z=self._last_z.get(key) if warm_start else None,
                                       on_progress=on_progress, should_stop=should_stop)
        if solution.success:
            self._last_z[key] = solution.z
        return solution
