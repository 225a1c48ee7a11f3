"""Fast mode: a transition flown by the guidance policy (guidance.py) on the simulator stepped
directly, without ROS. It uses the simulator, the disturbances and the policy of the ROS run,
as fast as the CPU allows. The robustness study and benchmarks/closed_loop.py fly it.

The ROS run differs in timing only:
- Here the plan's splines are flown at every physics step, and the tracking correction is
  held over each setpoint period. The ROS sim interpolates between setpoints behind its
  50 ms jitter buffer.
- The tracking law sees the state ``tracking_delay_s`` late (0.06 s, as over ROS).
- Alike in both: an aircraft with a tail holds the plan's pitch with its pitch augmentation
  at every physics step of the simulator (model/pitch_hold.py).
- A re-plan takes effect ``replan_latency_s`` after the state it planned from. In the ROS run
  that is the moment it arrives. Here it is a fixed figure (default 0.1 s, about the measured
  median), so the same seed gives the same flight on any machine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evtol_planner.closed_loop.guidance import Guidance, GuidanceConfig
from evtol_planner.model.dynamics import horizontal_speed_m_s
from evtol_planner.model.pitch import elevator_limit_rad

SETPOINT_RATE_HZ = 50.0
PHYSICS_RATE_HZ = 200.0
REPLAN_LATENCY_S = 0.1
# the state the tracking law sees is this old when its correction is flown: the ROS sim's 50 ms
# jitter buffer plus transport (the policy predicts across it, guidance.Tracker)
TRACKING_DELAY_S = 0.06


@dataclass
class FlightResult:
    mode: str
    time_s: np.ndarray
    states: np.ndarray             # (K, 6), inertial u, w
    speeds: np.ndarray             # (K, 3) rotor speeds flown
    wind_m_s: np.ndarray           # (K, 2)
    energy_j: float                # flown, to the end of the plan in force
    end_s: float                   # the end of the last plan in force
    final_speed_m_s: float         # horizontal ground speed at end_s
    planned_final_speed_m_s: float
    max_altitude_deviation_m: float
    guidance: Guidance
    faults: list
    elevator_rad: np.ndarray = None   # (K,) the elevator flown (with its pitch hold), 0 without a tail

    def summary(self, target_speed_m_s: float, band_m: float = 2.0, speed_tolerance_m_s: float = 1.0) -> dict:
        g = self.guidance.summary()
        return {"mode": self.mode, "final_speed_m_s": self.final_speed_m_s,
                "planned_final_speed_m_s": self.planned_final_speed_m_s,
                "final_speed_error_m_s": self.final_speed_m_s - target_speed_m_s,
                "max_altitude_deviation_m": self.max_altitude_deviation_m, "energy_j": self.energy_j,
                "duration_s": self.end_s, **g, "faults": list(self.faults),
                "success": bool(self.max_altitude_deviation_m <= band_m
                                and abs(self.final_speed_m_s - target_speed_m_s) <= speed_tolerance_m_s)}


def fly(cache, request, solution, disturbance=None, config: GuidanceConfig = GuidanceConfig(),
        replan_latency_s: float = REPLAN_LATENCY_S, simulator=None, on_replan=None,
        tracking_delay_s: float = TRACKING_DELAY_S) -> FlightResult:
    """Flies ``solution`` (the plan for the resolved ``request``) from hover under
    ``disturbance`` (evtol_planner.sim.disturbances.Disturbance) with the policy ``config``."""
    from evtol_planner.sim.simulator import Simulator

    ac = cache.aircraft
    sim = simulator or Simulator(ac, 1.0 / PHYSICS_RATE_HZ, request.altitude_m, disturbance=disturbance)
    if simulator is not None:
        sim.reset(disturbance)
    fallbacks_before = sim.fallback_steps         # a reused simulator counts on
    guidance = Guidance(cache, request, solution, config)
    if guidance.closed_loop:      # the re-plan grid's problem, built before the flight (as the planner node's worker does)
        cache.get(guidance.replan_request(np.asarray(solution.states)[0]))
    steps = int(round(PHYSICS_RATE_HZ / SETPOINT_RATE_HZ))
    period = steps / PHYSICS_RATE_HZ
    times, states, flown, elevators, winds, faults = [], [], [], [], [], []
    pending = None                  # (effective time, record, solution) of a re-plan on its way
    lag = int(round(tracking_delay_s / period))     # setpoint periods between a state and its correction
    offsets = np.arange(steps) / PHYSICS_RATE_HZ
    limit = elevator_limit_rad(ac)
    k = 0
    while True:
        t = k * period
        if t > guidance.end_s + 1e-9:
            break
        x = sim.sim.state.copy()
        if pending is not None and t + 1e-9 >= pending[0]:
            guidance.accept(pending[1], pending[2], now_s=t)
            if on_replan is not None:
                on_replan(pending[1], guidance)
            pending = None
        if pending is None and guidance.replan_due(t):
            record, sol = guidance.replan(t, x)
            if sol is None:
                guidance.accept(record, None)
                faults.append(f"re-plan at {t:.2f} s: {record.status} (the previous plan is flown on)")
            else:
                pending = (t + replan_latency_s, record, sol)
        seen_t, seen_x = (times[-lag], states[-lag]) if lag and len(states) >= lag else (t, x)
        speeds = guidance.setpoint(t, seen_x, seen_t)
        planned = guidance.reference.elevator_rad(t + offsets)             # (steps,)
        pitch = guidance.pitch_reference(t + offsets)                     # (steps, 2) or None
        elevator = float(planned[0]) if pitch is None else sim.held_elevator_rad(planned[0], *pitch[0])
        times.append(t)
        states.append(x)
        flown.append(speeds)
        elevators.append(elevator)
        winds.append(sim.wind_m_s)
        # the plan's splines at every physics step, the tracking correction held over the period
        spline = guidance.reference.speeds(t + offsets)              # (steps, 3)
        per_step = spline + (speeds - spline[0])
        try:      # the pitch hold, part of the vehicle, at every physics step in the simulator
            sim.step_many(np.clip(per_step, 0.0, ac.limits.rotor_speed_max_rad_s), np.clip(planned, -limit, limit),
                          pitch_reference=pitch)
        except ValueError as exc:     # a setpoint outside the sim's range: recorded, flight ends
            faults.append(f"sim refused a setpoint at {t:.2f} s: {exc}")
            break
        k += 1
    if sim.fallback_steps > fallbacks_before:
        faults.append(f"{sim.fallback_steps - fallbacks_before} sim steps fell back to the numeric BEM solve")
    states = np.array(states)
    time_s = np.array(times)
    h0 = request.altitude_m
    end = guidance.end_s
    final = np.array([np.interp(end, time_s, states[:, i]) for i in range(6)])
    ref_final = guidance.reference.states[-1]
    return FlightResult(
        mode=config.mode, time_s=time_s, states=states, speeds=np.array(flown), wind_m_s=np.array(winds),
        energy_j=float(sim.sim.energy_j), end_s=end,
        final_speed_m_s=float(horizontal_speed_m_s(final[0], final[1], final[2])),
        planned_final_speed_m_s=float(horizontal_speed_m_s(ref_final[0], ref_final[1], ref_final[2])),
        max_altitude_deviation_m=float(np.max(np.abs(states[:, 5] - h0))) if len(states) else math.nan,
        guidance=guidance, faults=faults, elevator_rad=np.array(elevators))
