"""Peer benchmark: the nominal transition of the default aircraft in Dymos (OpenMDAO), beside
the project's planner on the same problem, in one run.

    .venv/bin/python benchmarks/peer_dymos.py [--segments 40] [--out FILE.txt]   (default benchmarks/results/peer_dymos/DATE.txt)

The same physics, not a re-derivation: the ODE is an OpenMDAO component around the project's
own model at one point (``model.symbolic.map_node_function`` calling the rotor maps' splines,
the function the paper's march uses), vectorized over the nodes, with exact partials from the
same CasADi function's Jacobian (each node depends on its own inputs only: diagonal partials).
The same constraints and bounds (ocp/constraints.py), the same terminal conditions and the
same objective E. The differences in formulation are listed in DIFFERENCES and printed with
the results.
Each optimum is re-simulated through ``evtol-planner simulate`` (full BEM, DOP853), Dymos's from
its control polynomials (per segment, through its nodes) sampled at 201 uniform knots of a C²
spline, written as a plan file (``dymos_plan``).
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from results_path import run_stem  # noqa: E402

DIFFERENCES = (
    "controls: Dymos's own (a value per control node, continuous with continuous rate), not the project's "
    "natural cubic spline through 8 knots per rotor: more freedom, so E can be lower",
    "no regularization R in Dymos's objective (it minimizes E alone; ours adds R, 7.7 kJ or 0.05 % of E at the "
    "optimum, which moves E by +0.0025 %)",
    "the path constraints hold at Dymos's nodes, ours at the Hermite–Simpson points",
    "optimizer: SLSQP (ScipyOptimizeDriver; the best installable here: pyoptsparse, which would bring IPOPT or "
    "SNOPT to OpenMDAO, has no distribution on the package index), ours IPOPT",
    "the same tolerance 1e-8 means different things: SLSQP's on the change of the scaled objective, IPOPT's on "
    "the scaled KKT error",
)
STATES = ("u", "w", "theta", "q", "x", "h")
STATE_UNITS = ("m/s", "m/s", "rad", "rad/s", "m", "m")
STATE_REFS = (50.0, 5.0, 0.1, 0.1, 500.0, 100.0)       # the project's own scaling (ocp/layout.py)
CONTROLS = ("omega_front", "omega_rear", "omega_cruise")
ODE_OUTPUTS = ("u_dot", "w_dot", "theta_dot", "q_dot", "x_dot", "h_dot", "power_w",
               "lift_power_front", "lift_power_rear", "cruise_power", "horizontal_speed")
OUTPUT_UNITS = ("m/s**2", "m/s**2", "rad/s", "rad/s**2", "m/s", "m/s", "W", None, None, None, "m/s")   # powers: / limit


def point_function(aircraft):
    """CasADi (state (6), omega (3)) → ODE_OUTPUTS at one point, and its Jacobian: the project's
    map node at the aircraft's own mass and radii; powers relative to their limits, on the upper
    power P⁺ the limits hold on (as in the project's NLP)."""
    import casadi as ca

    from evtol_planner.model.backend import CASADI
    from evtol_planner.model.dynamics import horizontal_speed_m_s
    from evtol_planner.model.rotor_map import rotor_map
    from evtol_planner.model.symbolic import map_node_function

    p = [aircraft.mass_kg, aircraft.lift_rotor.radius_m, aircraft.cruise_rotor.radius_m]
    lift = rotor_map(aircraft.lift_rotor)
    node = map_node_function(aircraft, maps=(lift, lift, rotor_map(aircraft.cruise_rotor)))
    x, om = ca.SX.sym("x", 6), ca.SX.sym("om", 3)
    out = node(state=x, omega=om, p=p)
    lim, upper = aircraft.limits, out["upper_power"]
    y = ca.vertcat(out["xdot"], out["total_power"], upper[0] / lim.lift_power_max_w,
                   upper[1] / lim.lift_power_max_w, upper[2] / lim.cruise_power_max_w,
                   horizontal_speed_m_s(x[0], x[1], x[2], CASADI))
    v = ca.vertcat(x, om)
    return ca.Function("dymos_point", [x, om], [y, ca.jacobian(y, v)])


def build_problem(aircraft, transcription: str, segments: int, order: int = 3, tol: float = 1e-8,
                  maxiter: int = 500, optimizer: str = "SLSQP"):
    import dymos as dm
    import openmdao.api as om

    fn = point_function(aircraft)

    class TransitionODE(om.ExplicitComponent):
        def initialize(self):
            self.options.declare("num_nodes", types=int)

        def setup(self):
            nn = self.options["num_nodes"]
            self._map = fn.map(nn)
            for name, units in zip(STATES, STATE_UNITS):
                if name != "x":
                    self.add_input(name, shape=(nn,), units=units)
            for name in CONTROLS:
                self.add_input(name, shape=(nn,), units="rad/s")
            for name, units in zip(ODE_OUTPUTS, OUTPUT_UNITS):
                self.add_output(name, shape=(nn,), units=units)
            ar = np.arange(nn)
            for name in ODE_OUTPUTS:
                self.declare_partials(name, list(STATES[:4]) + ["h"] + list(CONTROLS), rows=ar, cols=ar)

        def _evaluate(self, inputs):
            nn = self.options["num_nodes"]
            x = np.vstack([inputs[n] if n != "x" else np.zeros(nn) for n in STATES])
            om_ = np.vstack([inputs[n] for n in CONTROLS])
            y, jac = self._map(x, om_)
            return np.asarray(y), np.asarray(jac)          # (11, nn), (11, 9·nn)

        def compute(self, inputs, outputs):
            y, _ = self._evaluate(inputs)
            for i, name in enumerate(ODE_OUTPUTS):
                outputs[name] = y[i]

        def compute_partials(self, inputs, partials):
            nn = self.options["num_nodes"]
            _, jac = self._evaluate(inputs)
            jac = jac.reshape(11, nn, 9)                    # node k's Jacobian in columns 9k … 9k+8
            wrt = list(STATES) + list(CONTROLS)
            for i, name in enumerate(ODE_OUTPUTS):
                for j, var in enumerate(wrt):
                    if var != "x":
                        partials[name, var] = jac[i, :, j]

    lim, mission = aircraft.limits, aircraft.mission
    h0, band = mission.altitude_m, mission.altitude_band_m
    tx = (dm.Radau if transcription == "radau" else dm.GaussLobatto)(num_segments=segments, order=order)
    prob = om.Problem(reports=False)
    prob.driver = om.ScipyOptimizeDriver(optimizer=optimizer, tol=tol, maxiter=maxiter, disp=False)
    prob.driver.declare_coloring()
    traj = prob.model.add_subsystem("traj", dm.Trajectory())
    phase = traj.add_phase("phase0", dm.Phase(ode_class=TransitionODE, transcription=tx))
    phase.set_time_options(fix_initial=True, duration_bounds=(2.0, 60.0), duration_ref=10.0)
    bounds = {"theta": (-lim.pitch_max_rad, lim.pitch_max_rad), "h": (h0 - band, h0 + band)}
    for name, units, ref in zip(STATES, STATE_UNITS, STATE_REFS):
        lo, hi = bounds.get(name, (None, None))
        phase.add_state(name, units=units, fix_initial=True, rate_source=f"{name}_dot", ref=ref, defect_ref=ref,
                        lower=lo, upper=hi, targets=[name] if name != "x" else [])
    phase.add_state("E", units="J", fix_initial=True, rate_source="power_w", ref=1e7, defect_ref=1e7)
    for name in CONTROLS:
        phase.add_control(name, units="rad/s", lower=0.0, upper=lim.rotor_speed_max_rad_s, ref=100.0,
                          continuity=True, rate_continuity=True)
    for name in ("lift_power_front", "lift_power_rear", "cruise_power"):
        phase.add_path_constraint(name, lower=0.0, upper=1.0)
    phase.add_boundary_constraint("h", loc="final", equals=h0, ref=100.0)
    phase.add_boundary_constraint("q", loc="final", equals=0.0, ref=0.1)
    phase.add_boundary_constraint("horizontal_speed", loc="final", lower=mission.final_speed_m_s, ref=50.0)
    for name in CONTROLS[:2]:                                       # Ω_lift,f = 0 (constraints.py)
        phase.add_boundary_constraint(name, loc="final", equals=0.0, ref=100.0)
    phase.add_objective("E", loc="final", ref=1e7)
    prob.model.linear_solver = om.DirectSolver()
    return prob, phase


def initial_guess(phase, aircraft, project_plan):
    """From the same kind of start as the project's planner (ocp/problem.py initial_guess):
    the project's initial guess of states and rotor speeds, interpolated onto Dymos's nodes."""
    t, st, om_ = project_plan
    phase.set_time_val(initial=0.0, duration=float(t[-1]))
    for i, name in enumerate(STATES):
        phase.set_state_val(name, st[:, i], time_vals=t)
    phase.set_state_val("E", [0.0, 1.5e7])
    for i, name in enumerate(CONTROLS):
        phase.set_control_val(name, om_[:, i], time_vals=t)


def project_initial_guess(aircraft):
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.request import PlanRequest, resolve_request

    req = resolve_request(PlanRequest(), aircraft)
    problem = TransitionProblem(aircraft)
    v = problem.layout.split(problem.initial_guess(req))
    t = problem.fractions * v["duration"]
    return t, v["states"].T, v["rotor_speeds"].T


def control_history(time_s, values, segments: int, degree: int):
    """Dymos's controls between its nodes: in each segment the polynomial of ``degree``
    (transcription order − 1) through the segment's nodes (exact: they lie on it). → a
    function of time giving (…, 3) rad/s."""
    nodes = len(time_s) // segments
    starts, ends, coeffs = [], [], []
    for k in range(segments):
        t, v = time_s[k * nodes:(k + 1) * nodes], values[k * nodes:(k + 1) * nodes]
        starts.append(t[0]), ends.append(t[-1])
        coeffs.append(np.polynomial.polynomial.polyfit((t - t[0]) / (t[-1] - t[0]), v, degree))
    starts, ends = np.array(starts), np.array(ends)

    def evaluate(t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, segments - 1)
        out = np.empty((len(t), values.shape[1]))
        for j, seg in enumerate(k):
            x = (t[j] - starts[seg]) / (ends[seg] - starts[seg])
            out[j] = np.polynomial.polynomial.polyval(x, coeffs[seg])
        return out
    return evaluate


def dymos_plan(aircraft, time_s, states, energy_j, history, knots: int = 201) -> dict:
    """Dymos's optimum as a plan file ``evtol-planner simulate`` reads (docs/plan_schema.md):
    its controls as natural cubic splines through ``knots`` uniform samples of its own control
    polynomials (C², so the adaptive re-simulation is not slowed by kinks), its states and E."""
    from evtol_planner.model.dynamics import ROTOR_GROUPS, STATE_NAMES, horizontal_speed_m_s

    duration = float(time_s[-1])
    samples = np.maximum(history(np.linspace(0.0, duration, knots)), 0.0)
    final = states[-1]
    return {"schema": "evtol-transition/plan/1", "transcription": "dymos", "energy_j": energy_j, "duration_s": duration,
            "final_speed_m_s": float(horizontal_speed_m_s(final[0], final[1], final[2])),
            "control_points": {g: samples[:, i].tolist() for i, g in enumerate(ROTOR_GROUPS)},
            "time_s": list(map(float, time_s)),
            "states": {n: states[:, i].tolist() for i, n in enumerate(STATE_NAMES)},
            "request": {"final_speed_m_s": aircraft.mission.final_speed_m_s},
            "config": {"mass_kg": aircraft.mass_kg, "lift_rotor_diameter_m": 2 * aircraft.lift_rotor.radius_m,
                       "cruise_rotor_diameter_m": 2 * aircraft.cruise_rotor.radius_m}}


def resimulate_plan(plan: dict, workdir: Path, rtol=1e-8) -> dict:
    from evtol_planner.io import write_json
    path, out = workdir / "plan.json", workdir / "resim_plan.json"
    write_json(plan, path)
    subprocess.run([str(Path(sys.executable).parent / "evtol-planner"), "simulate", str(path), "--json", str(out),
                    "--rtol", str(rtol)], check=True, capture_output=True, text=True)
    return json.loads(out.read_text())


def solve_dymos(aircraft, transcription, segments, order=3, tol=1e-8, maxiter=500, workdir=None,
                optimizer="SLSQP", resim_rtol=1e-8):
    """One Dymos solve → row dict (times, iterations, E, T, η, re-simulated E at DOP853's
    ``resim_rtol``)."""
    import dymos as dm

    from evtol_planner.model.dynamics import transition_efficiency

    guess = project_initial_guess(aircraft)
    workdir = Path(workdir or tempfile.mkdtemp())
    workdir.mkdir(parents=True, exist_ok=True)
    cwd = os.getcwd()
    os.chdir(workdir)                  # OpenMDAO writes its coloring and output files here
    try:
        t0 = time.perf_counter()
        prob, phase = build_problem(aircraft, transcription, segments, order, tol, maxiter, optimizer)
        prob.setup(check=False)
        initial_guess(phase, aircraft, guess)
        prob.final_setup()
        t1 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            dm.run_problem(prob, run_driver=True, simulate=False)
        t2 = time.perf_counter()
        result = prob.driver._scipy_optimize_result          # the SciPy optimizer's own result
        iterations, message, success = int(getattr(result, "nit", -1)), str(result.message), bool(result.success)
        ts = lambda n: np.asarray(prob.get_val(f"traj.phase0.timeseries.{n}")).ravel()
        time_s = ts("time")
        states = np.stack([ts(n) for n in STATES], -1)
        energy = float(ts("E")[-1])
        duration = float(time_s[-1])
        history = control_history(time_s, np.stack([ts(n) for n in CONTROLS], -1), segments, order - 1)
        resim = resimulate_plan(dymos_plan(aircraft, time_s, states, energy, history), workdir, resim_rtol)
        nodes = len(time_s)
    finally:
        os.chdir(cwd)
    eta = float(transition_efficiency(aircraft.mass_kg, aircraft.gravity_m_s2, states[0], states[-1], energy))
    return {"solver": f"Dymos {transcription} ({segments} segments, order {order}), {optimizer}", "build_s": t1 - t0,
            "solve_s": t2 - t1, "iterations": iterations, "success": success, "message": message,
            "energy_j": energy, "duration_s": duration, "efficiency": eta, "nodes": nodes,
            "resim_energy_j": resim["energy_j"], "resim_final_speed_m_s": resim["final_speed_m_s"],
            "resim_final_h_m": resim["states"]["h_m"][-1]}


def solve_project(aircraft, workdir):
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.plan import plan_from_solution
    from evtol_planner.request import PlanRequest, resolve_request

    req = resolve_request(PlanRequest(), aircraft)
    t0 = time.perf_counter()
    problem = TransitionProblem(aircraft)
    t1 = time.perf_counter()
    sol = problem.solve(req)
    t2 = time.perf_counter()
    plan = plan_from_solution(sol, aircraft)
    resim = resimulate_plan(plan, Path(workdir))
    return {"solver": "evtol-planner (Hermite–Simpson, 60 intervals, 8 knots), IPOPT", "build_s": t1 - t0,
            "solve_s": t2 - t1, "iterations": sol.iterations, "success": sol.success, "message": sol.status,
            "energy_j": sol.energy_j, "duration_s": sol.duration_s, "efficiency": plan.efficiency,
            "nodes": len(sol.time_s), "resim_energy_j": resim["energy_j"],
            "resim_final_speed_m_s": resim["final_speed_m_s"], "resim_final_h_m": resim["states"]["h_m"][-1]}


def differences() -> str:
    return "".join(f"#   * {d}\n" for d in DIFFERENCES)


def table(rows, ours) -> str:
    head = ("| solver | nodes | build [s] | solve [s] | iterations | E [MJ] | T [s] | η [%] | re-sim E [MJ] | "
            "re-sim ΔE | re-sim V_f [m/s] | re-sim h_f − h_0 [m] | solve time / ours | status |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        lines.append(f"| {r['solver']} | {r['nodes']} | {r['build_s']:.2f} | {r['solve_s']:.2f} | {r['iterations']} | "
                     f"{r['energy_j'] / 1e6:.3f} | {r['duration_s']:.2f} | {100 * r['efficiency']:.2f} | "
                     f"{r['resim_energy_j'] / 1e6:.3f} | {100 * (r['resim_energy_j'] / r['energy_j'] - 1):+.3f} % | "
                     f"{r['resim_final_speed_m_s']:.2f} | {r['resim_final_h_m'] - 100.0:+.2f} | "
                     f"{r['solve_s'] / ours['solve_s']:.1f}× | {'ok' if r['success'] else 'FAILED'}: {r['message'][:40]} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--segments", type=int, default=20, help="Radau segments (order 3); Gauss–Lobatto gets 1.5× "
                    "as many, for about the same number of nodes")
    ap.add_argument("--maxiter", type=int, default=500, help="SLSQP iterations")
    ap.add_argument("--full-grid-iterations", type=int, default=40,
                    help="SLSQP iterations of the extra row on the project's grid size (Radau, 40 segments: "
                         "120 nodes); 0 skips it")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from evtol_planner.config import load_aircraft
    import dymos
    import openmdao

    ac = load_aircraft(None)
    work = Path(tempfile.mkdtemp(prefix="peer_dymos_"))
    ours = solve_project(ac, work)
    print(f"ours: {ours['solve_s']:.2f} s, E {ours['energy_j'] / 1e6:.4f} MJ", flush=True)
    rows = [ours]
    runs = [("radau", args.segments, args.maxiter), ("gauss-lobatto", int(round(1.5 * args.segments)), args.maxiter)]
    if args.full_grid_iterations:
        runs.append(("radau", 40, args.full_grid_iterations))
    for tx, segments, maxiter in runs:
        row = solve_dymos(ac, tx, segments, maxiter=maxiter, workdir=work / f"{tx}_{segments}")
        row["solver"] += f", ≤ {maxiter} iterations"
        print(f"{row['solver']}: {row['solve_s']:.1f} s, {row['iterations']} it, E {row['energy_j'] / 1e6:.4f} MJ, "
              f"re-sim {row['resim_energy_j'] / 1e6:.4f} MJ, {row['message']}", flush=True)
        rows.append(row)
    header = (f"# .venv/bin/python benchmarks/peer_dymos.py --segments {args.segments} --maxiter {args.maxiter} "
              f"--full-grid-iterations {args.full_grid_iterations}, {datetime.date.today().isoformat()}, "
              f"{platform.node()}: {os.cpu_count()} cores, Python {platform.python_version()}, "
              f"dymos {dymos.__version__}, openmdao {openmdao.__version__}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}\n"
              "# default aircraft, nominal transition (45 m/s, 100 m). Differences in formulation:\n")
    text = header + differences() + table(rows, ours) + "\n"
    print(text)
    out = Path(args.out) if args.out else run_stem("peer_dymos", ".txt")
    out.write_text(text)
    (out.with_suffix(".json")).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
