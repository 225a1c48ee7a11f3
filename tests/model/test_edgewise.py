"""Rotors in edgewise flow (model/edgewise.py): the axial limit, Glauert's forward-flight
momentum theory, the translational-lift power bucket and the H-force."""
import dataclasses

import numpy as np
import pytest

from helpers import DATA

from evtol_planner.model.bem import rotor_loads
from evtol_planner.model.edgewise import edgewise_rotor_loads

RHO = 1.2


def _trimmed(rotor, thrust_n, edgewise_m_s, inflow="drees"):
    """(Ω, loads) at which the rotor gives ``thrust_n`` at edgewise speed V_e, V_x = 0 (secant on Ω)."""
    omegas, errors = [90.0, 110.0], []
    for omega in omegas:
        errors.append(float(edgewise_rotor_loads(rotor, omega, 0.0, edgewise_m_s, RHO, inflow=inflow).thrust_n) - thrust_n)
    for _ in range(30):
        omega = omegas[-1] - errors[-1] * (omegas[-1] - omegas[-2]) / (errors[-1] - errors[-2])
        omegas.append(omega)
        errors.append(float(edgewise_rotor_loads(rotor, omega, 0.0, edgewise_m_s, RHO, inflow=inflow).thrust_n) - thrust_n)
        if abs(errors[-1]) < 1e-7 * thrust_n:
            break
    loads = edgewise_rotor_loads(rotor, omegas[-1], 0.0, edgewise_m_s, RHO, inflow=inflow)
    assert loads.converged and abs(errors[-1]) < 1e-6 * thrust_n
    return omegas[-1], loads


def _glauert_induced_velocity(thrust_n, radius_m, edgewise_m_s):
    """Glauert: v = v_h²/√(V² + v²) (level disk, V_x = 0), v_h = √(T/(2ρπR²)); the positive root
    of v⁴ + V²v² − v_h⁴ = 0."""
    v_h2 = thrust_n / (2 * RHO * np.pi * radius_m**2)
    return np.sqrt(-0.5 * edgewise_m_s**2 + np.sqrt(0.25 * edgewise_m_s**4 + v_h2**2))


@pytest.mark.parametrize("which", ["lift_rotor", "cruise_rotor"])
def test_in_axial_flow_it_is_the_axial_bem(default_aircraft, paper_aircraft, which):
    """V_e = 0 over Ω 0–200 rad/s × V_x −5…45 m/s, including stopped rotors in descent and
    windmilling ones: thrust and torque of bem.rotor_loads within 1e-9 (measured 1e-15), an
    H-force of rounding only (the azimuth sum of sin ψ)."""
    for ac in (default_aircraft, paper_aircraft):
        rotor = getattr(ac, which)
        omega, axial = np.meshgrid(np.linspace(0.0, 200.0, 9), np.array([-5.0, -1.0, 0.0, 2.0, 15.0, 45.0]))
        edge = edgewise_rotor_loads(rotor, omega, axial, 0.0, RHO)
        ref = rotor_loads(rotor, omega, axial, RHO)
        np.testing.assert_allclose(edge.thrust_n, ref.thrust_n, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(edge.torque_nm, ref.torque_nm, rtol=1e-9, atol=1e-9)
        assert np.all(np.abs(edge.h_force_n) <= 1e-12 * (np.abs(ref.thrust_n) + 1)) and np.all(edge.converged)


def test_uniform_inflow_follows_glauerts_momentum_theory(default_aircraft):
    """Band stated in advance: induced power P_i = T·v̄ within 5 % of Glauert's T·v at the same
    thrust for μ 0.05–0.4 of the hover tip speed (0.05–0.48 at the trimmed one), with uniform
    inflow and no tip or hub loss (the assumptions of
    Glauert's theory; measured −2.6 %…−0.2 %: the annuli's non-uniform hover inflow). The lift
    rotor trimmed by Ω to the hover weight share of the default aircraft."""
    rotor = dataclasses.replace(default_aircraft.lift_rotor, tip_loss=False, hub_loss=False)
    thrust = default_aircraft.mass_kg * default_aircraft.gravity_m_s2 / 8
    omega_hover, _ = _trimmed(rotor, thrust, 0.0, "uniform")
    for mu in (0.05, 0.1, 0.2, 0.3, 0.4):
        edgewise = mu * omega_hover * rotor.radius_m
        omega, loads = _trimmed(rotor, thrust, edgewise, "uniform")
        ratio = float(loads.induced_velocity_m_s) / _glauert_induced_velocity(thrust, rotor.radius_m, edgewise)
        print(f"mu {edgewise / (omega * rotor.radius_m):.3f}: T v / (T v_Glauert) = {ratio:.4f}")
        assert abs(ratio - 1) <= 0.05


def test_translational_lift_and_the_power_bucket(default_aircraft):
    """The default lift rotor at the hover weight share, Drees inflow with tip and hub loss:
    - induced velocity falls with speed as Glauert's does, within 10 % after normalizing by
      hover (measured +1…+8 %: the Drees distribution and tip loss);
    - shaft power plus the power of the rotor's own in-plane drag, P + H·V_e, falls from hover
      to a minimum at μ 0.2–0.5 at least 25 % below hover (measured −40 % at μ 0.34) and rises
      beyond (μ 0.65 above the minimum): the power bucket."""
    rotor = default_aircraft.lift_rotor
    thrust = default_aircraft.mass_kg * default_aircraft.gravity_m_s2 / 8
    omega_hover, hover = _trimmed(rotor, thrust, 0.0)
    v_h = _glauert_induced_velocity(thrust, rotor.radius_m, 0.0)
    mus, power = [0.0], [float(hover.power_w)]
    for mu in (0.1, 0.2, 0.3, 0.35, 0.4, 0.5, 0.65):
        edgewise = mu * omega_hover * rotor.radius_m
        omega, loads = _trimmed(rotor, thrust, edgewise)
        mus.append(edgewise / (omega * rotor.radius_m))
        power.append(float(loads.power_w + loads.h_force_n * edgewise))
        if mu <= 0.4:
            glauert = _glauert_induced_velocity(thrust, rotor.radius_m, edgewise) / v_h
            assert abs(float(loads.induced_velocity_m_s / hover.induced_velocity_m_s) / glauert - 1) <= 0.10
    power, mus = np.array(power), np.array(mus)
    print(np.round(mus, 3), np.round(power / power[0], 3))
    k = int(np.argmin(power))
    assert 0.2 <= mus[k] <= 0.5 and power[k] <= 0.75 * power[0]
    assert np.all(np.diff(power[:k + 1]) < 0) and power[-1] > power[k]


def test_the_h_force_opposes_the_edgewise_stream_and_grows_with_it(default_aircraft):
    """At fixed Ω: H = 0 in axial flow, H > 0 (along the stream) and increasing in V_e for 0–40
    m/s, odd in V_e (the stream from the other side reverses it) while thrust is even."""
    for rotor, omega in ((default_aircraft.lift_rotor, 100.0), (default_aircraft.cruise_rotor, 150.0)):
        speeds = np.array([0.0, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0])
        loads = edgewise_rotor_loads(rotor, omega, 0.0, speeds, RHO)
        assert abs(loads.h_force_n[0]) <= 1e-12 * loads.thrust_n[0] and np.all(np.diff(loads.h_force_n) > 0)
        mirrored = edgewise_rotor_loads(rotor, omega, 0.0, -speeds, RHO)
        np.testing.assert_allclose(mirrored.h_force_n, -loads.h_force_n, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(mirrored.thrust_n, loads.thrust_n, rtol=1e-9)


def test_the_dynamics_carry_the_h_forces(default_aircraft):
    """``rotor_flow: edgewise``: eqs 1–2 by hand from each rotor's edgewise loads at u = 20,
    w = 0.5 m/s, θ = 0.05 rad (the lift rotors see V_x = −w, V_e = u; the cruise rotor V_x = u,
    V_e = w): u̇ = −g sin θ + (F_ax + T_c − 4(H_1 + H_2))/m, ẇ = g cos θ + (F_az − 4(T_1 + T_2) − H_c)/m,
    within 1e-9; the simulator then steps this model (its compiled kernels are axial)."""
    import math

    from evtol_planner.model.aircraft import evaluate_model
    from evtol_planner.model.atmosphere import density_kg_m3
    from evtol_planner.model.wing import wing_forces_body_n
    from evtol_planner.sim.simulator import Simulator

    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    state, speeds = np.array([20.0, 0.5, 0.05, 0.0, 0.0, 100.0]), np.array([95.0, 90.0, 150.0])
    out = evaluate_model(ac, state, speeds)
    rho = float(density_kg_m3(100.0))
    front = edgewise_rotor_loads(ac.lift_rotor, 95.0, -0.5, 20.0, rho)
    rear = edgewise_rotor_loads(ac.lift_rotor, 90.0, -0.5, 20.0, rho)
    cruise = edgewise_rotor_loads(ac.cruise_rotor, 150.0, 20.0, 0.5, rho)
    fax, faz, *_ = wing_forces_body_n(ac.wing, 20.0, 0.5, rho)
    m, g = ac.mass_kg, ac.gravity_m_s2
    du = -g * math.sin(0.05) + (fax + cruise.thrust_n - 4 * (front.h_force_n + rear.h_force_n)) / m
    dw = g * math.cos(0.05) + (faz - 4 * (front.thrust_n + rear.thrust_n) - cruise.h_force_n) / m
    assert out.derivative[0] == pytest.approx(float(du), rel=1e-9)
    assert out.derivative[1] == pytest.approx(float(dw), rel=1e-9)
    assert front.h_force_n > 50 and out.rotor_h_force_n[0] == pytest.approx(float(front.h_force_n), rel=1e-12)
    # the axial model of the same aircraft differs by the translational lift
    axial = evaluate_model(default_aircraft, state, speeds)
    assert out.rotor_thrust_n[0] > 1.05 * axial.rotor_thrust_n[0]
    sim = Simulator(ac, step_s=1 / 200)
    assert sim._kernel is None
    sim.set_rotor_speeds(sim.hover_speeds_rad_s)
    sim.step()
    assert np.all(np.isfinite(sim.sim.state))


def _beaver():
    """The Beaver propeller of Sinnige et al. 2019 and their Fig. 10 (tests/data/beaver)."""

    from evtol_planner.config import load_rotor
    data_dir = DATA / "beaver"
    return load_rotor(data_dir / "beaver.yaml"), np.loadtxt(data_dir / "sinnige2019_fig10_ct.csv")


def _beaver_ct(rotor, alpha_deg, pitch_offset_deg=0.0):
    """CT = T/(ρn²D⁴) at J = 0.9, V = 40 m/s, the shaft at incidence α: V_x = V cos α, V_e = V sin α."""
    rotor = dataclasses.replace(rotor, twist_rad=rotor.twist_rad + np.radians(pitch_offset_deg))
    speed, rho, diameter = 40.0, 1.225, 2 * rotor.radius_m
    n = speed / (0.9 * diameter)
    alpha = np.radians(alpha_deg)
    loads = edgewise_rotor_loads(rotor, 2 * np.pi * n, speed * np.cos(alpha), speed * np.sin(alpha), rho)
    assert np.all(loads.converged)
    return loads.thrust_n / (rho * n**2 * diameter**4)


def test_a_propeller_at_incidence_against_sinnige_2019():
    """Published data: the 4-bladed TU Delft Beaver propeller (D = 0.237 m, 23.9° at 0.75 R) at
    J = 0.9 and 40 m/s, its axis at 0–20° to the stream (Sinnige et al. 2019, J. Aircraft
    56(1), Fig. 10; geometry, polar and digitized data as in FLOWUnsteady, tests/data/beaver).
    Bands (docs/model.md):
    - the incidence effect as given: CT(α)/CT(0) within ±0.06 of the measured ratio
      (measured −0.049…+0.012; the data rise 35 % to 20°, the model 32 %);
    - with the blade angle set so that CT(0) is the measured 0.0541 (one collective offset,
      −1.36°: at this lightly loaded J the axial BEM with one XFOIL polar is 41 % high as given,
      and dCT/dβ = 0.0165 per degree), CT within ±10 % at every α (measured −3.3…+9.5 %).
    Without the edgewise speed (the axial BEM at V cos α alone) the ratio reaches only 1.23 at
    20°, 0.12 off: both bands on the ratio fail. Drees's and uniform inflow differ here by
    < 0.1 %: this propeller at μ ≤ 0.1 does not tell them apart."""
    from scipy.optimize import brentq

    rotor, exp = _beaver()
    alpha, measured = exp[:, 0], exp[:, 1]
    ct = _beaver_ct(rotor, alpha)
    ratio_error = ct / ct[0] - measured / measured[0]
    print("ratio error", np.round(ratio_error, 3))
    assert np.all(np.abs(ratio_error) <= 0.06), ratio_error
    assert ct[-1] / ct[0] > 1.25                       # the rise itself, not a flat line within the band
    ct0 = float(np.interp(0.0, alpha, measured))
    offset = brentq(lambda o: float(_beaver_ct(rotor, 0.0, o)) - ct0, -3.0, 0.0, xtol=1e-6)
    assert -1.5 < offset < -1.2, offset
    error = _beaver_ct(rotor, alpha, offset) / measured - 1
    print("offset", offset, "CT error", np.round(error, 3))
    assert np.all(np.abs(error) <= 0.10), error


def test_the_loads_are_continuous_where_an_annulus_flow_reverses(default_aircraft):
    """Where the lift rotors fly in the transition (ψ −0.05…0.01, χ 0.25–0.4) the inboard
    annuli's mean axial flow u_x changes sign; Glauert's mass-flow speed U = √(V_e² + u_x²) is
    continuous there (a signed U jumps by 2V_e). A slow rotor at μ ≈ 0.5 (Ω = 30 rad/s, V_e
    18–32 m/s) has reverse flow on the retreating side inboard of r = V_e/Ω, where φ_ψ passes ±π;
    α wrapped onto the periodic polar keeps the loads continuous. Both show in the thrust's
    second difference over the sweep, relative to the thrust: measured ≤ 4.4e-3 and 1.6e-4; with
    a signed U and no wrap 3.6e-2…5.4e-2 and 8e-3 (and Glauert's U without the wrap does not
    converge at Ω 30 rad/s, V_x −1 m/s, V_e 25 m/s)."""
    rotor = default_aircraft.lift_rotor
    r = rotor.radius_m
    psi = np.arange(-0.05, 0.0101, 0.0025)
    base = 100.0
    omega, axial = base * np.cos(psi) / r, base * np.sin(psi)
    for chi in (0.25, 0.3, 0.4):
        loads = edgewise_rotor_loads(rotor, omega, axial, base * np.tan(chi), RHO)
        u_x = axial[:, None] + loads.inflow[0]
        assert np.all(loads.converged)
        assert np.any(u_x < 0) and np.any(u_x > 0)                # the sweep crosses u_x = 0
        roughness = np.abs(np.diff(loads.thrust_n, 2)).max() / np.abs(loads.thrust_n).max()
        assert roughness < 1e-2, (chi, roughness)
    edgewise = np.linspace(18.0, 32.0, 29)
    loads = edgewise_rotor_loads(rotor, 30.0, -1.0, edgewise, RHO)
    assert np.all(loads.converged)
    assert edgewise[0] / 30.0 > rotor.r_m[rotor.evaluated][0]     # reverse flow at the inboard stations
    roughness = np.abs(np.diff(loads.thrust_n, 2)).max() / np.abs(loads.thrust_n).max()
    assert roughness < 2e-3, roughness


def test_the_axial_bems_stalled_plates_join_the_balances_in_a_strong_edgewise_stream(default_aircraft):
    """At ψ = atan(V_x/Ω_a R) ≈ −0.347 the lift rotor's innermost annulus (r/R 0.21) switches in
    the axial BEM between a momentum solution and a stalled plate (no solution). A slow lift
    rotor in cruise (χ 1.32: μ ≈ 4) flies there. Beyond PLATE_JOIN_ANGLE_RAD the plate's annulus
    is balanced too (Glauert's U ≥ |V_e| gives it a mass flow), so the thrust runs on through
    the switch: second difference ≤ 2e-4 of the thrust over ψ −0.368…−0.324 in 0.004 rad steps
    (measured 1.3e-5; with the plate kept, a 0.5 N step of 130 N: 4e-3). Below the join angle the plate stays a
    plate: at χ 0.3 that annulus carries no induced velocity on the plate side."""
    from evtol_planner.model.bem import inflow_angle_and_momentum, station_geometry
    from evtol_planner.model.edgewise import PLATE_JOIN_ANGLE_RAD

    rotor = default_aircraft.lift_rotor
    r, base = rotor.radius_m, 100.0
    psi = np.linspace(-0.368, -0.324, 12)
    omega, axial = base * np.cos(psi) / r, base * np.sin(psi)
    _, exists = inflow_angle_and_momentum(omega, axial, rotor, station_geometry(rotor))
    assert np.any(exists[:, 0]) and not np.all(exists[:, 0])       # the sweep crosses the switch
    assert 0.3 < PLATE_JOIN_ANGLE_RAD < 1.32
    loads = edgewise_rotor_loads(rotor, omega, axial, base * np.tan(1.32), RHO)
    assert np.all(loads.converged)
    assert np.all(loads.inflow[0][:, 0] > 5.0)                      # the plate's annulus is balanced
    roughness = np.abs(np.diff(loads.thrust_n, 2)).max() / np.abs(loads.thrust_n).max()
    assert roughness < 2e-4, roughness
    low = edgewise_rotor_loads(rotor, omega, axial, base * np.tan(0.3), RHO)
    assert np.all(low.inflow[0][~exists[:, 0], 0] == 0.0)


def test_near_axial_flow_every_solve_continues_from_the_axial_solution(default_aircraft):
    """The cruise rotor early in the transition (Ω 109.3 rad/s, V_x 7.06 m/s, V_e −0.71 m/s) has
    an annulus (r/R 0.33) with two solutions, v 17.9 and 10.2 m/s, 164 N of thrust apart; the
    re-simulation, warm-started in time, reached the second while the maps' table holds the
    first. Below WARM_START_MIN_ANGLE_RAD a start is therefore ignored: the loads are those of
    the solve without it. Beyond (a lift rotor at χ 0.5) the start is used and converges."""
    from evtol_planner.model.edgewise import WARM_START_MIN_ANGLE_RAD

    rotor = default_aircraft.cruise_rotor
    fresh = edgewise_rotor_loads(rotor, 109.3, 7.06, -0.712, RHO)
    v, u_theta = fresh.inflow
    assert 17.0 < v[3] < 19.0
    other_root = v.copy()
    other_root[3] = 10.2
    other = edgewise_rotor_loads(rotor, 109.3, 7.06, -0.712, RHO, start=(other_root, u_theta))
    assert other.thrust_n == fresh.thrust_n and np.all(other.inflow[0] == v)
    lift = default_aircraft.lift_rotor
    edgewise = 100.0 * np.tan(0.5)
    assert 0.5 > WARM_START_MIN_ANGLE_RAD
    base = edgewise_rotor_loads(lift, 100.0 / lift.radius_m, 0.0, edgewise, RHO)
    near = edgewise_rotor_loads(lift, 100.0 / lift.radius_m, 0.0, edgewise + 0.1, RHO, start=base.inflow)
    again = edgewise_rotor_loads(lift, 100.0 / lift.radius_m, 0.0, edgewise + 0.1, RHO)
    assert near.converged and abs(near.thrust_n / again.thrust_n - 1) < 1e-6


def test_resimulation_counts_the_evaluations_with_an_annulus_unsolved(default_aircraft, monkeypatch):
    """``resimulate`` in edgewise flow reports how many model evaluations left an annulus's
    balances unmet, and when: none in hover at trim; those the model reports (here: a window
    of time made to report so) with their time span; None in axial flow."""
    from evtol_planner.model import aircraft as aircraft_module
    from evtol_planner.model.aircraft import hover_trim
    from evtol_planner.ocp import resimulate as resim_module

    ac = dataclasses.replace(default_aircraft, rotor_flow="edgewise")
    omega = hover_trim(ac)[0]

    def schedule(t):
        return np.broadcast_to([omega, omega, 0.0], np.shape(t) + (3,)).copy()
    schedule.elevator_rad = lambda t: 0.0 * np.asarray(t)
    x0 = ac.initial_state()
    run = resim_module.resimulate(ac, schedule, 0.05, x0, output_times=[0.0, 0.05])
    assert run["unconverged_evaluations"] == 0 and run["unconverged_time_span_s"] is None
    axial = resim_module.resimulate(default_aircraft, schedule, 0.05, x0, output_times=[0.0, 0.05])
    assert axial["unconverged_evaluations"] is None
    clock = {"t": 0.0}
    real = aircraft_module.evaluate_model

    def reporting(aircraft, state, speeds, **kw):
        out = real(aircraft, state, speeds, **kw)
        if 0.02 <= clock["t"] <= 0.03 and out.converged is not None:
            out = dataclasses.replace(out, converged=np.zeros_like(out.converged, dtype=bool))
        return out

    monkeypatch.setattr(resim_module, "evaluate_model", reporting)
    original = schedule

    def timed(t):
        clock["t"] = float(np.max(t))
        return original(t)
    timed.elevator_rad = schedule.elevator_rad
    run = resim_module.resimulate(ac, timed, 0.05, x0, output_times=[0.0, 0.05])
    first, last = run["unconverged_time_span_s"]
    assert run["unconverged_evaluations"] > 0 and 0.02 <= first <= last <= 0.03
