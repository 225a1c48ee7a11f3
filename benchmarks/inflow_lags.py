"""Time constants of the simulator's dynamic inflow along the nominal transition.

    .venv/bin/python benchmarks/inflow_lags.py [--out FILE]

At every 20th point of the default plan (benchmarks/data/plan_default_collocation.json, a frozen default plan) the
flight state and rotor speeds are held, the annulus inflow is the numeric model's quasi-steady
solution (model/edgewise.py), and the eigenvalues λ of ∂ż/∂z of the dynamic inflow
(edgewise.inflow_rates, through symbolic.edgewise_node_function) are taken there: every Re λ < 0
is a stable lag, 1/|Re λ| its time constant, and RK4 at the sim's 5 ms step is stable for
h|λ| < 2.78 on the real axis. Prints one line per point and the ranges.
"""
import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from evtol_planner.config import load_aircraft  # noqa: E402
from evtol_planner.plan import read_plan  # noqa: E402

PLAN = ROOT / "benchmarks" / "data" / "plan_default_collocation.json"
STEP_S = 1 / 200


def main(argv=None):
    import casadi as ca

    from evtol_planner.model.aircraft import evaluate_model
    from evtol_planner.model.dynamics import STATE_NAMES
    from evtol_planner.model.symbolic import edgewise_node_function
    from evtol_planner.ocp.resimulate import schedule_from_plan
    from evtol_planner.sim.edgewise_kernel import inflow_vector

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="also write the report to this file")
    args = parser.parse_args(argv)
    plan = read_plan(PLAN)
    aircraft = replace(load_aircraft(), rotor_flow="edgewise")
    node = edgewise_node_function(aircraft, environment=True, vectorized=True)
    z = ca.MX.sym("z", node.size1_in("inflow"))
    x, om = ca.MX.sym("x", 6), ca.MX.sym("om", 3)
    p = [aircraft.mass_kg, aircraft.lift_rotor.radius_m, aircraft.cruise_rotor.radius_m]
    rate = node(state=x, omega=om, inflow=z, p=p, elevator=0.0, env=[0, 0, 1, 1, 1, 1, 1, 1, 1])["inflow_rate"]
    jacobian = ca.Function("jacobian", [x, om, z], [ca.jacobian(rate, z)])
    schedule = schedule_from_plan(plan)
    t = np.asarray(plan.time_s)
    lines = [f"aircraft: {aircraft.name}, the dynamic inflow's eigenvalues at the default plan's points"]
    slowest, fastest = [], []
    for k in range(0, len(t), 20):
        state = np.array([plan.states[n][k] for n in STATE_NAMES])
        speeds = schedule(np.array([t[k]]))[0]
        z_star = inflow_vector(evaluate_model(aircraft, state, speeds).phi_rad)
        n = len(z_star) // 2
        keep = np.tile((z_star[:n] != 0) | (z_star[n:] != 0), 2)        # the plates have no lag
        lam = np.linalg.eigvals(np.array(jacobian(state, speeds, z_star))[np.ix_(keep, keep)])
        slowest.append(-lam.real.max())
        fastest.append(-lam.real.min())
        lines.append(f"t {t[k]:6.2f} s, u {state[0]:5.1f} m/s: Re λ from {lam.real.min():8.1f} to "
                     f"{lam.real.max():7.2f} 1/s, |Im λ| ≤ {np.abs(lam.imag).max():5.1f} 1/s")
    lines.append(f"time constants {1e3 / max(fastest):.1f} ms to {1e3 / min(slowest):.0f} ms; all stable: "
                 f"{min(slowest) > 0}; largest h|λ| at the 5 ms step {STEP_S * max(fastest):.2f} (RK4: 2.78)")
    report = "\n".join(lines)
    print(report)
    if args.out:
        args.out.write_text(report + "\n")


if __name__ == "__main__":
    main()
