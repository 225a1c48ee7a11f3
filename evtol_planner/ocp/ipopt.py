"""IPOPT through CasADi: named option sets, progress and cancellation, and the fallback policy.

Every option set is measured against its alternatives in benchmarks/results/plan_options/2026-12-16.txt
(benchmarks/plan_options.py builds its variants from these sets too)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

WARM_MAX_ITERATIONS = 300   # IPOPT iterations of a warm-started solve before it is given up

# the cold solve. LOQO's barrier rule: fewer iterations than the quality-function search on the
# nominal plan and no spurious infeasibility at the top of the final-speed range. MUMPS with the
# QAMD ordering: the fastest factorization of this KKT system of ~2.5k rows (METIS pays off only
# on larger ones). The measurements: benchmarks/plan_options.py and its results.
COLD = {"print_level": 0, "tol": 1e-8, "constr_viol_tol": 1e-8, "max_iter": 1500, "mu_strategy": "adaptive",
        "mu_oracle": "loqo", "mumps_pivot_order": 6, "sb": "yes"}
# a re-solve from a previous primal point, with IPOPT's own start for the multipliers and
# barrier: 75, 52, 50 iterations for V_f 40/46/50 from the 45 m/s optimum, 1.16 s in all against
# 1.22 s from a primal-dual start (40, 53, 112: better near the previous target, worse far from
# it). A warm start that has not converged after WARM_MAX_ITERATIONS is not near its optimum:
# the cold solve follows.
WARM = dict(COLD, max_iter=WARM_MAX_ITERATIONS)
# the adaptive barrier update is fastest here but can wander off to a spurious infeasibility
# on this nonconvex problem; the monotone (Fiacco–McCormick) update is the last resort
MONOTONE = dict(COLD, mu_strategy="monotone")
# a closed-loop re-plan from the shifted previous optimum: a looser tolerance and few
# iterations; one that does not converge in them is late, and the previous plan is flown on.
# 45 iterations of ~2.2 ms keep the re-plan latency p95 at 0.10–0.13 s on a 2-core machine
# (at 60 more re-plans converge, and p95 is ~25 % longer: benchmarks/results/replan_corpus/2026-12-17.md)
REPLAN_MAX_ITERATIONS = 45
REPLAN = dict(COLD, tol=1e-6, constr_viol_tol=1e-6, acceptable_tol=1e-4, acceptable_iter=3,
              max_iter=REPLAN_MAX_ITERATIONS)
# with the previous re-plan's multipliers too: IPOPT's warm start of the primal-dual point, a
# small initial barrier and tight bound pushes (from an optimum itself: 0 iterations)
REPLAN_PRIMAL_DUAL = dict(REPLAN, warm_start_init_point="yes", mu_init=1e-6, mu_strategy="monotone",
                          warm_start_bound_push=1e-9, warm_start_slack_bound_push=1e-9,
                          warm_start_mult_bound_push=1e-9)
REPLAN_POLICY = (("shifted previous plan", "replan", "warm"),)
REPLAN_PRIMAL_DUAL_POLICY = (("shifted previous plan and multipliers", "replan_primal_dual", "warm"),)
OPTION_SETS = {"cold": COLD, "warm": WARM, "monotone": MONOTONE, "replan": REPLAN,
               "replan_primal_dual": REPLAN_PRIMAL_DUAL}


@dataclass
class Progress:
    iteration: int
    objective: float          # the scaled objective times its scale: J
    constraint_violation: float
    elapsed_s: float


class IterationCallback(ca.Callback):
    """IPOPT's intermediate callback: ``handler(f, g)`` at every iteration; a true return
    stops the solve (status User_Requested_Stop)."""

    def __init__(self, nx, ng, np_):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_ = nx, ng, np_
        self.handler = None
        self.construct("iteration_callback", {"enable_fd": False})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        sizes = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng, "lam_p": self.np_}
        if name == "f":
            return ca.Sparsity.scalar()
        return ca.Sparsity.dense(sizes[name]) if name in sizes else ca.Sparsity(0, 0)

    def eval(self, arg):
        stop = False
        if self.handler is not None:
            stop = bool(self.handler(float(arg[1]), np.asarray(arg[2]).ravel()))
        return [1 if stop else 0]


class Solvers:
    """One NLP's IPOPT instances, one per option set, each built on first use. ``options``
    are the nlpsol options shared by all (exact derivatives, …)."""

    def __init__(self, nlp: dict, ng: int, n_parameters: int, options: dict):
        self.callback = IterationCallback(nlp["x"].shape[0], ng, n_parameters)
        self._nlp = nlp
        self._options = {"print_time": False, "iteration_callback": self.callback,
                         "iteration_callback_ignore_errors": False, **options}
        self._built = {}

    def __getitem__(self, name: str):
        """The solver of option set ``name`` (OPTION_SETS)."""
        return self.with_options(name, OPTION_SETS[name])

    def with_options(self, name: str, ipopt_options: dict):
        """A solver of this NLP with ``ipopt_options``, built once per name (benchmarks compare
        option sets through this)."""
        if name not in self._built:
            self._built[name] = ca.nlpsol(f"transition_{name}", "ipopt", self._nlp,
                                          dict(self._options, ipopt=ipopt_options))
        return self._built[name]

    def solve(self, args: dict, cold_start, warm_start=None, on_iteration=None, policy=None, max_iterations=None):
        """The fallback policy: from ``warm_start`` (a previous primal point) with WARM, then
        from ``cold_start`` (an array, or a function computing it when first needed) with
        COLD, then MONOTONE, each tried only when the one before failed and the user did not
        stop it. ``policy`` replaces that list: (label, option set, "warm" | "cold") entries;
        ``max_iterations`` caps every attempt's IPOPT iterations.
        Returns (result, stats of the last attempt, attempts as 'start: status' strings,
        iterations over all attempts)."""
        policy = policy or ((["warm start", "warm", "warm"],) if warm_start is not None else ()) + (
            ("initial guess", "cold", "cold"), ("initial guess, monotone barrier", "monotone", "cold"))
        starts = {"warm": lambda: warm_start, "cold": cold_start if callable(cold_start) else (lambda: cold_start)}
        plan = [(label, name, starts[start]) for label, name, start in policy if start == "cold" or warm_start is not None]
        attempts, iterations = [], 0
        self.callback.handler = on_iteration
        try:
            for label, name, z0 in plan:
                solver = (self[name] if max_iterations is None else
                          self.with_options(f"{name}_max{int(max_iterations)}",
                                            dict(OPTION_SETS[name], max_iter=int(max_iterations))))
                result = solver(x0=z0(), **args)
                stats = dict(solver.stats())
                attempts.append(f"{label}: {stats.get('return_status')}")
                iterations += int(stats.get("iter_count", 0))
                if stats.get("success") or stats.get("return_status") == "User_Requested_Stop":
                    break
        finally:
            self.callback.handler = None
        return result, stats, attempts, iterations


def progress_handler(lbg, ubg, objective_scale, on_progress=None, should_stop=None):
    """An ``on_iteration`` for ``Solvers.solve``: reports Progress and asks ``should_stop``."""
    t0, count = time.perf_counter(), [0]

    def handler(f, g):
        if on_progress is not None:
            violation = float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))
            on_progress(Progress(count[0], f * objective_scale, violation, time.perf_counter() - t0))
        count[0] += 1
        return bool(should_stop and should_stop())
    return handler
