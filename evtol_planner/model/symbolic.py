"""The model at one evaluation point as CasADi functions, built from the one physics definition
(the same functions the numeric model runs, on the CasADi back end). Outputs are named: call a
function with keyword inputs and read its outputs by name, e.g. ``node(state=x, …)["xdot"]``.

Three rotor forms:
  ``bem_node_function``  the BEM at every station with the inflow angles Φ as an input (eq 14's
                         residual R(Φ) an output): the simulator's kernel solves R = 0 by Newton.
  ``edgewise_node_function``  the BEM over azimuth (edgewise.py) with the annulus unknowns
                         (v, u_θ) as an input and their balances an output: the simulator's
                         kernel in edgewise flow.
  ``map_node_function``  every rotor from its map c_T(ψ), c_Q(ψ) (rotor_map.py): no Φ; the
                         optimizer's model, with the maps as point data (``map_data_function``)
                         or the splines called in the graph.
"""
from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from .airfoil import PIECE_ROWS, IndexedPiecesPolar, LocalPiecesPolar, TablePolar
from .atmosphere import density_kg_m3
from .backend import CASADI
from .bem import aerodynamic_speed_rad_s, inflow_residual, integrate_loads, station_geometry, station_loads
from .environment import VECTOR_FIELDS as ENVIRONMENT_FIELDS
from .dynamics import RotorForces, rotor_axial_speeds_m_s, rotor_edgewise_speeds_m_s, state_derivative
from .wind import air_relative_velocity_m_s
from .rotor_map import (advance_angle_rad, reference_speed_squared_m2_s2, thrust_from_coefficient_n,
                        torque_from_coefficient_nm)
from .rotor_map_2d import TAYLOR_TERMS, edgewise_angle_rad, edgewise_reference_speed_squared_m2_s2

BEM_NODE_OUTPUTS = ("xdot", "power", "residual", "alpha", "lift", "thrust", "torque", "total_power",
                    "electrical_power")
EDGEWISE_NODE_OUTPUTS = ("xdot", "power", "residual", "alpha", "lift", "thrust", "torque", "h_force", "total_power",
                         "electrical_power", "speed_scale", "inflow_rate")
MAP_NODE_OUTPUTS = ("xdot", "power", "alpha", "lift", "thrust", "torque", "total_power", "upper_power",
                    "electrical_power")
MAP_DATA_ROWS = 10   # per rotor: ψ0, then value, slope, curvature of c_T, c_Q and c_Q⁺
MAP_2D_DATA_ROWS = 2 + 4 * len(TAYLOR_TERMS)   # edgewise flow: ψ0, χ0, then c_T, c_Q, c_Q⁺, c_H's terms


def map_data_rows(aircraft) -> int:
    """Rows of point data per rotor: the axial maps' or the edgewise maps' (rotor_map_2d.py)."""
    return MAP_2D_DATA_ROWS if aircraft.rotor_flow == "edgewise" else MAP_DATA_ROWS


def rotor_groups(aircraft):
    """(rotor, slice of Φ rows) for the front lift, rear lift and cruise rotors."""
    n_l, n_c = aircraft.lift_rotor.num_evaluated, aircraft.cruise_rotor.num_evaluated
    return ((aircraft.lift_rotor, slice(0, n_l)), (aircraft.lift_rotor, slice(n_l, 2 * n_l)),
            (aircraft.cruise_rotor, slice(2 * n_l, 2 * n_l + n_c)))


def _dynamics_outputs(aircraft, x, p, thrusts, powers, elevator, air=None, h_forces=(0.0, 0.0, 0.0)):
    """ẋ (eqs 1–6 with eqs 19–21), α, L, the total shaft power (eq 24) and the power taken
    from the battery (powertrain.py; the shaft power without one) from one rotor of each
    group's thrust, power and H-force (``air``: the air-relative body velocity, None in still
    air; ``elevator``: δ_e, which only an aircraft with a tail feels, pitch.py)."""
    forces = RotorForces(*thrusts, *powers, *h_forces)
    xdot, extras = state_derivative(aircraft, [x[i] for i in range(6)], forces, mass_kg=p[0], ops=CASADI,
                                    air_velocity_m_s=air, elevator_rad=elevator)
    return {"xdot": ca.vertcat(*xdot), "alpha": extras["alpha_rad"], "lift": extras["lift_n"],
            "total_power": extras["power_w"], "electrical_power": extras["electrical_power_w"]}


def bem_node_function(aircraft, polar_pieces=False, environment=False) -> ca.Function:
    """(state, omega[3], phi, p = [mass, R_lift, R_cruise], elevator) → BEM_NODE_OUTPUTS: ẋ, P per
    rotor, the normalized BEM residuals R/√(V_tip² + V_x² + 1) (eq 14), α, L, T and Q per rotor,
    total power (eqs 1–6, 14–21). A table polar enters as a never-inlined spline call; with
    ``polar_pieces`` it is instead an input ``pieces`` of its exact local spline pieces
    (PIECE_ROWS × nΦ, ``TablePolar.local_pieces``), so the simulator's step is arithmetic.
    With ``environment`` an input ``env`` (environment.VECTOR_FIELDS: wind, mass factor,
    thrust and power factors) is the simulated world's: forces from the air-relative velocity,
    each group's T and Q scaled, the mass p[0]·mass_factor."""
    groups = rotor_groups(aircraft)
    n_phi = groups[-1][1].stop
    x, omega, phi, p = ca.SX.sym("state", 6), ca.SX.sym("omega", 3), ca.SX.sym("phi", n_phi), ca.SX.sym("p", 3)
    elevator = ca.SX.sym("elevator")
    pieces = ca.SX.sym("pieces", PIECE_ROWS * n_phi) if polar_pieces else None
    env = ca.SX.sym("env", len(ENVIRONMENT_FIELDS)) if environment else None
    rho = density_kg_m3(x[5], CASADI)
    air = None if env is None else air_relative_velocity_m_s(x[0], x[1], x[2], env[0], env[1], CASADI)
    axial = rotor_axial_speeds_m_s(*((x[0], x[1]) if air is None else air))
    radius = (p[1], p[1], p[2])
    thrusts, torques, powers, residuals = [], [], [], []
    for i, (rotor, rows) in enumerate(groups):
        if pieces is not None and isinstance(rotor.airfoil, TablePolar):
            d = tuple(pieces[j * n_phi:(j + 1) * n_phi][rows] for j in range(PIECE_ROWS))
            rotor = replace(rotor, airfoil=LocalPiecesPolar(d, rotor.airfoil.alpha_range_rad))
        geom = station_geometry(rotor, radius[i], column=True)
        vx, om, phi_g = axial[i], omega[i], phi[rows]
        tip_speed = aerodynamic_speed_rad_s(om, CASADI) * geom.r
        residuals.append(inflow_residual(phi_g, om, vx, rotor, geom, CASADI) / ca.sqrt(tip_speed**2 + vx**2 + 1.0))
        dt, dq = station_loads(phi_g, om, vx, rho, rotor, geom, CASADI)
        thrust, torque = integrate_loads(dt, dq, geom, CASADI)
        if env is not None:
            thrust, torque = env[3 + i] * thrust, env[6 + i] * torque
        thrusts.append(thrust)
        torques.append(torque)
        powers.append(torque * om)     # P = QΩ
    mp = p if env is None else ca.vertcat(p[0] * env[2], p[1], p[2])
    out = _dynamics_outputs(aircraft, x, mp, thrusts, powers, elevator, air)
    out.update(power=ca.vertcat(*powers), residual=ca.vertcat(*residuals), thrust=ca.vertcat(*thrusts),
               torque=ca.vertcat(*torques))
    values = [out[name] for name in BEM_NODE_OUTPUTS]
    if polar_pieces:
        # the residual and the loads each rebuild the section state (sin φ, the loss factor,
        # …): common-subexpression elimination shares them in the simulator's kernel (1 sin,
        # 2 acos per station instead of 8, 4)
        values = ca.cse(values)
    inputs = {"state": x, "omega": omega, "phi": phi, "p": p, "elevator": elevator,
              **({"pieces": pieces} if polar_pieces else {}),
              **({"env": env} if env is not None else {})}
    return ca.Function("bem_node", list(inputs.values()), values, list(inputs), list(BEM_NODE_OUTPUTS))


def _vector_azimuth_means(terms, psi, airfoil, ops):
    """``edgewise.azimuth_means`` as MX vector arithmetic over every (ψ, station) element at
    once (a few loops in the generated C instead of an unrolled graph: small code, fast to
    compile), a table polar as its pieces found by index (``IndexedPiecesPolar``: exact)."""
    from .edgewise import blade_element

    m, n = len(psi), terms[1].numel()
    columns = [ca.repmat(t, 1, m * n) if t.numel() == 1 else ca.repmat(ca.MX(t).T, 1, m) for t in terms]
    along = [ca.MX(ca.kron(ca.DM(values).T, ca.DM.ones(1, n))) for values in (np.sin(psi), np.cos(psi))]  # k·n + j
    foil = IndexedPiecesPolar(airfoil) if isinstance(airfoil, TablePolar) else airfoil
    out = blade_element(*along, *columns, airfoil=foil, ops=ops)
    return tuple(ca.sum2(ca.reshape(r, n, m)) / m for r in out)


def edgewise_node_function(aircraft, environment=False, vectorized=False) -> ca.Function:
    """(state, omega[3], inflow, p = [mass, R_lift, R_cruise], elevator[, env]) →
    EDGEWISE_NODE_OUTPUTS: the model at one point with every rotor resolved over azimuth
    (edgewise.py). ``inflow`` holds each annulus's unknowns, v of every station of the front,
    rear and cruise rotor (``rotor_groups`` order), then u_θ of each; ``residual`` is the
    annulus balances (thrust's, then torque's) over their scale (V_tip² + V_x² + V_e²)·c, as
    the numeric Newton measures them (``speed_scale``: √(V_tip² + V_x² + V_e²) per station);
    ``inflow_rate`` is d(inflow)/dt of the dynamic inflow (``edgewise.inflow_rates``). Loads
    T = ρ∫B/2 c⟨W²C_x⟩dr, Q, P = QΩ and H per rotor, ẋ
    with the H-forces (eqs 1–2, 19–21). ``env`` as in ``bem_node_function``. ``vectorized``
    (the simulator's kernel): MX, every blade element at once (``_vector_azimuth_means``)."""
    from .edgewise import annulus_balances, azimuth_means, azimuths_rad, inflow_rates

    groups = rotor_groups(aircraft)
    n = groups[-1][1].stop
    # the kernel's form is MX: its station vectors stay vectors, so the C stays small
    sym = ca.MX.sym if vectorized else ca.SX.sym
    x, omega, inflow, p = sym("state", 6), sym("omega", 3), sym("inflow", 2 * n), sym("p", 3)
    elevator = sym("elevator")
    env = sym("env", len(ENVIRONMENT_FIELDS)) if environment else None
    rho = density_kg_m3(x[5], CASADI)
    air = None if env is None else air_relative_velocity_m_s(x[0], x[1], x[2], env[0], env[1], CASADI)
    body = (x[0], x[1]) if air is None else air
    axial, along = rotor_axial_speeds_m_s(*body), rotor_edgewise_speeds_m_s(*body)
    radius = (p[1], p[1], p[2])
    psi = azimuths_rad()
    means = _vector_azimuth_means if vectorized else azimuth_means
    thrusts, torques, powers, h_forces, f_thrust, f_torque, speeds = [], [], [], [], [], [], []
    v_rates, theta_rates = [], []
    for i, (rotor, rows) in enumerate(groups):
        geom = station_geometry(rotor, radius[i], column=True)
        om, vx, ve = omega[i], axial[i], along[i]
        f1, f2, (thrust_be, torque_be, h_be) = annulus_balances(inflow[:n][rows], inflow[n:][rows], om, vx, ve,
                                                                rotor, geom, psi, ops=CASADI, means=means)
        speed2 = (aerodynamic_speed_rad_s(om, CASADI) * geom.radius) ** 2 + vx**2 + ve**2
        speeds.append(ca.repmat(ca.sqrt(speed2), rows.stop - rows.start, 1))
        f_thrust.append(f1 / (speed2 * geom.chord))
        f_torque.append(f2 / (speed2 * geom.chord))
        v_rate, theta_rate = inflow_rates(f1, f2, geom)
        v_rates.append(v_rate)
        theta_rates.append(theta_rate)
        thrust, torque = integrate_loads(rho * thrust_be, rho * torque_be, geom, CASADI)
        h_force = rho * ca.sum1(h_be * geom.weight)
        if env is not None:
            thrust, h_force, torque = env[3 + i] * thrust, env[3 + i] * h_force, env[6 + i] * torque
        thrusts.append(thrust)
        torques.append(torque)
        powers.append(torque * om)     # P = QΩ
        h_forces.append(h_force)
    mp = p if env is None else ca.vertcat(p[0] * env[2], p[1], p[2])
    out = _dynamics_outputs(aircraft, x, mp, thrusts, powers, elevator, air, h_forces=h_forces)
    out.update(power=ca.vertcat(*powers), residual=ca.vertcat(*f_thrust, *f_torque), thrust=ca.vertcat(*thrusts),
               torque=ca.vertcat(*torques), h_force=ca.vertcat(*h_forces), speed_scale=ca.vertcat(*speeds),
               inflow_rate=ca.vertcat(*v_rates, *theta_rates))
    inputs = {"state": x, "omega": omega, "inflow": inflow, "p": p, "elevator": elevator,
              **({"env": env} if env is not None else {})}
    return ca.Function("edgewise_node", list(inputs.values()), ca.cse([out[k] for k in EDGEWISE_NODE_OUTPUTS]),
                       list(inputs), list(EDGEWISE_NODE_OUTPUTS))


def _taylor(terms, d_psi, d_chi):
    """The second-order Taylor model of one coefficient from its TAYLOR_TERMS values."""
    v, v_p, v_c, v_pp, v_pc, v_cc = terms
    return v + d_psi * (v_p + 0.5 * d_psi * v_pp + d_chi * v_pc) + d_chi * (v_c + 0.5 * d_chi * v_cc)


def map_node_function(aircraft, maps=None) -> ca.Function:
    """(state, omega[3], p = [mass, R_lift, R_cruise], elevator, q = map data) → MAP_NODE_OUTPUTS: the
    model at one point with every rotor from its map, T = ρs²πR² c_T(ψ), Q = ρs²πR³ c_Q(ψ),
    P = QΩ, and P⁺ = Ω ρs²πR³ c_Q⁺(ψ) ≥ P (``upper_power``, what the power limits hold on)
    (rotor_map.py); in edgewise flow (``aircraft.rotor_flow``) the same over (ψ, χ) with s_e
    and the H-forces in eqs 1–2 (rotor_map_2d.py). The coefficients enter as second-order
    Taylor models about (ψ0, χ0) (q, ``map_data_rows`` per rotor, ``map_data_function``):
    exact value, slope and curvature at the current iterate, and a polynomial to
    differentiate. With ``maps`` (front, rear, cruise) the splines themselves are called
    instead and there is no q (the paper's march: one symbolic graph)."""
    edgewise = aircraft.rotor_flow == "edgewise"
    rows = map_data_rows(aircraft)
    x, omega, p = ca.SX.sym("state", 6), ca.SX.sym("omega", 3), ca.SX.sym("p", 3)
    elevator = ca.SX.sym("elevator")
    q = ca.SX.sym("q", rows * 3) if maps is None else None
    rho = density_kg_m3(x[5], CASADI)
    axial = rotor_axial_speeds_m_s(x[0], x[1])
    along = rotor_edgewise_speeds_m_s(x[0], x[1])
    radius = (p[1], p[1], p[2])
    thrusts, torques, powers, upper_powers, h_forces = [], [], [], [], []
    for i in range(3):
        psi = advance_angle_rad(omega[i], axial[i], radius[i], CASADI)
        if edgewise:
            chi = edgewise_angle_rad(omega[i], axial[i], along[i], radius[i], CASADI)
            s2 = edgewise_reference_speed_squared_m2_s2(omega[i], axial[i], along[i], radius[i], CASADI)
            if maps is None:
                data = [q[rows * i + j] for j in range(rows)]
                n = len(TAYLOR_TERMS)
                c_thrust, c_torque, c_torque_upper, c_h = (
                    _taylor(data[2 + n * k:2 + n * (k + 1)], psi - data[0], chi - data[1]) for k in range(4))
            else:
                c_thrust, c_torque, c_torque_upper, c_h = maps[i].casadi_function()(psi, chi)
            h_forces.append(thrust_from_coefficient_n(c_h, rho, s2, radius[i]))    # H = ρs²πR² c_H
        else:
            s2 = reference_speed_squared_m2_s2(omega[i], axial[i], radius[i], CASADI)
            if maps is None:
                psi0, *data = (q[rows * i + j] for j in range(rows))
                d = psi - psi0
                c_thrust, c_torque, c_torque_upper = (v + d * (v1 + 0.5 * d * v2) for v, v1, v2 in
                                                      (data[0:3], data[3:6], data[6:9]))
            else:
                c_thrust, c_torque, c_torque_upper = maps[i].casadi_function()(psi)
            h_forces.append(0.0)
        torque = torque_from_coefficient_nm(c_torque, rho, s2, radius[i])
        thrusts.append(thrust_from_coefficient_n(c_thrust, rho, s2, radius[i]))
        torques.append(torque)
        powers.append(torque * omega[i])     # P = QΩ
        upper_powers.append(torque_from_coefficient_nm(c_torque_upper, rho, s2, radius[i]) * omega[i])
    out = _dynamics_outputs(aircraft, x, p, thrusts, powers, elevator, h_forces=h_forces)
    out.update(power=ca.vertcat(*powers), thrust=ca.vertcat(*thrusts), torque=ca.vertcat(*torques),
               upper_power=ca.vertcat(*upper_powers))
    inputs = {"state": x, "omega": omega, "p": p, "elevator": elevator, **({"q": q} if q is not None else {})}
    return ca.Function("map_node", list(inputs.values()), [out[n] for n in MAP_NODE_OUTPUTS], list(inputs),
                       list(MAP_NODE_OUTPUTS))


def map_data_function(maps, edgewise=False) -> ca.Function:
    """(state, omega[3], p = [mass, R_lift, R_cruise]) → q, ``map_node_function``'s point data
    (``map_data_rows`` per rotor) at the point's own angles: ψ0 (and χ0 in edgewise flow),
    then each spline's value and derivatives there (``RotorMap.taylor_function``,
    ``EdgewiseRotorMap.taylor_function``). ``maps``: the front, rear and cruise maps of the
    radii p[1], p[2]."""
    x, omega, p = ca.SX.sym("state", 6), ca.SX.sym("omega", 3), ca.SX.sym("p", 3)
    axial = rotor_axial_speeds_m_s(x[0], x[1])
    along = rotor_edgewise_speeds_m_s(x[0], x[1])
    radius = (p[1], p[1], p[2])
    rows = []
    for i in range(3):
        psi = advance_angle_rad(omega[i], axial[i], radius[i], CASADI)
        if edgewise:
            chi = edgewise_angle_rad(omega[i], axial[i], along[i], radius[i], CASADI)
            rows += [psi, chi, *maps[i].taylor_function()(psi, chi)]
        else:
            rows += [psi, *maps[i].taylor_function()(psi)]
    return ca.Function("map_data", [x, omega, p], [ca.vertcat(*rows)], ["state", "omega", "p"], ["q"])

