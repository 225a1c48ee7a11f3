"""The planner node's re-plans in a process of their own, so that a solve never holds the GIL
the setpoint stream needs (measured in one process: the stream stalled for 0.5 s during
re-plans and the sim timed out). ``ReplanWorker`` runs guidance.solve_replan there."""
from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

_CACHE = None


def _start(config):
    """The worker's start: its own problem cache. SIGINT (sent to the whole process group by a
    terminal or by evtol-planner run) is the parent's to handle: the parent then closes it."""
    global _CACHE
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent()
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.cache import ProblemCache
    _CACHE = ProblemCache(load_aircraft(config or None))


def _exit_with_parent():
    """SIGTERM to this worker when the planner dies, even by SIGKILL (Linux prctl
    PR_SET_PDEATHSIG): an orphaned worker would keep the planner's stdout open."""
    import ctypes
    import os
    import signal
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:          # the parent died before prctl took effect
        os._exit(0)


def _build(request):
    _CACHE.get(request)       # the re-plan grid's problem, built (and its maps loaded) before it is needed
    return True


def _solve(request, previous, elapsed_s, multipliers, max_iterations):
    from evtol_planner.closed_loop.guidance import solve_replan
    return solve_replan(_CACHE, request, previous, elapsed_s, multipliers, max_iterations)


class ReplanWorker:
    """One worker process (spawned: no fork of a threaded ROS process)."""

    def __init__(self, config: str, warm_request=None):
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_start, initargs=(config,))
        if warm_request is not None:
            self._pool.submit(_build, warm_request)

    def __call__(self, request, previous, elapsed_s, multipliers, max_iterations):
        return self._pool.submit(_solve, request, previous, elapsed_s, multipliers, max_iterations).result()

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)
