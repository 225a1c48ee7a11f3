"""The sweep loop every study runs: independent points on a local process pool or a Dask
cluster through one code path, each record written as soon as its point finishes, with
resume. The studies (studies.py, robustness.py) give it their tasks, their point function and
their summary."""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

SCHEDULER_CONNECT_TIMEOUT_S = 10.0


class StudyError(ValueError):
    """A study cannot run as asked (bad resume file, unreachable scheduler): a one-line message."""


def contiguous_chains(tasks, workers):
    """The tasks as ``workers`` contiguous chains (neighbours stay together)."""
    n = max(1, min(workers, len(tasks)))
    bounds = np.linspace(0, len(tasks), n + 1).astype(int)
    return [tasks[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def independent_chains(tasks):
    """Every task its own chain: points that share nothing but the seed's result."""
    return [[t] for t in tasks]


class _Inline:
    """The executor interface run_sweep uses, in this process (one worker)."""

    class _Done:
        def __init__(self, value):
            self._value = value

        def result(self):
            return self._value

    def submit(self, fn, *args):
        return self._Done(fn(*args))

    @staticmethod
    def wait(futures):
        return set(futures)


def _load_resume(out_path, parameters):
    """(successful records by key, the seed record) from a previous run's file."""
    try:
        saved = json.loads(Path(out_path).read_text())
    except (json.JSONDecodeError, OSError) as exc:
        raise StudyError(f"cannot resume from {out_path}: {exc}")
    if parameters is not None and saved.get("parameters") != parameters:
        raise StudyError(f"cannot resume from {out_path}: it was run with {saved.get('parameters')}, "
                         f"not {parameters}")
    done = {r["key"]: r for r in saved.get("results", []) if r.get("success")}
    return done, saved.get("seed") or {}


def _executor(scheduler, workers, todo):
    """(submit, wait, close, number of workers) of a Dask client, a process pool or inline."""
    if scheduler is not None:
        import distributed
        try:
            client = distributed.Client(scheduler, timeout=SCHEDULER_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"--scheduler {scheduler}: cannot connect within "
                             f"{SCHEDULER_CONNECT_TIMEOUT_S:.0f} s ({type(exc).__name__}: {exc})".splitlines()[0])
        n_workers = max(1, len(client.scheduler_info()["workers"]))
        return (lambda *a: client.submit(*a, pure=False),
                lambda fs: distributed.wait(fs, return_when="FIRST_COMPLETED").done, client.close, n_workers)
    if workers > 1 and len(todo) > 1:
        import concurrent.futures as cf
        pool = cf.ProcessPoolExecutor(max_workers=workers)
        return pool.submit, (lambda fs: cf.wait(fs, return_when=cf.FIRST_COMPLETED).done), pool.shutdown, workers
    inline = _Inline()
    return inline.submit, inline.wait, (lambda: None), 1


def run_sweep(tasks, point_fn, out_path=None, workers=None, scheduler=None, resume=False, summary_fn=None,
              progress=sys.stderr, study="", chains=None, seed=None, parameters=None):
    """Runs ``point_fn(task, warm) → (record, warm)`` (a study's point, e.g. paper.solve_point)
    on every task; returns the records in task order.

    Continuation: the ``seed`` task (default: the first chain's first task) runs first; then
    the chains (``chains(todo)`` → lists of tasks, default ``contiguous_chains`` over the
    workers) run in parallel, each starting from the seed's ``warm`` and each point from the
    one before it. The same loop drives a local process pool (``workers``, default all
    cores) and a Dask cluster (``scheduler`` address). Every record is written to
    ``out_path`` (JSON, atomically replaced) as soon as its point finishes, with
    ``parameters`` (what the tasks were made from) and the seed's record under "seed" when
    the seed is not one of the tasks; ``summary_fn(records, seed_record)`` adds "summary".
    With ``resume`` the tasks recorded there as successful are skipped (the seed runs again
    for its warm start); a file made with other ``parameters`` is refused."""
    from evtol_planner.io import atomic_write_text

    done, seed_record = {}, {}
    if resume and out_path and Path(out_path).exists():
        done, seed_record = _load_resume(out_path, parameters)
    todo = [t for t in tasks if t["key"] not in done]
    workers = workers or os.cpu_count() or 1
    t0 = time.monotonic()
    failures = 0

    def write(final=False):
        if out_path:
            records = [done[t["key"]] for t in tasks if t["key"] in done]
            payload = {"study": study, "complete": len(records) == len(tasks), "results": records}
            if parameters is not None:
                payload["parameters"] = parameters
            if seed_record:
                payload["seed"] = seed_record
            # the summary once complete, and in the final file even when points are missing
            if summary_fn is not None and (payload["complete"] or final):
                payload["summary"] = summary_fn(records, seed_record or None)
            atomic_write_text(out_path, json.dumps(payload, indent=1))

    def report(record):
        n_done = len(done)
        elapsed = time.monotonic() - t0
        rate = (n_done - (len(tasks) - len(todo))) / elapsed if elapsed > 0 else 0
        eta = (len(tasks) - n_done) / rate if rate > 0 else float("nan")
        width = 30
        bar = "#" * int(width * n_done / max(1, len(tasks)))
        print(f"[{study}] [{bar:<{width}s}] {n_done}/{len(tasks)} done, {failures} failed, "
              f"{elapsed:.0f} s, ETA {eta:.0f} s  ({record['key']}: {record['status']}, "
              f"{record.get('iterations', 0)} it, {record.get('wall_s', 0.0):.1f} s)", file=progress, flush=True)

    submit, wait, close, n_workers = _executor(scheduler, workers, todo)
    task_keys = {t["key"] for t in tasks}
    if not todo:
        seed = None              # resumed with every point on file: nothing to run
    if seed is None and todo:
        seed = (chains(todo) if chains else contiguous_chains(todo, n_workers))[0][0]
    rest = [t for t in todo if seed is None or t["key"] != seed["key"]]
    chain_list = [c for c in (chains(rest) if chains else contiguous_chains(rest, n_workers)) if c]
    try:
        # the seed alone; every chain then starts from its result (a cold solve costs several
        # warm ones)
        pending = {submit(point_fn, seed, None): (None, -1)} if seed else {}
        while pending:
            for future in wait(list(pending)):
                chain, i = pending.pop(future)
                record, warm = future.result()
                if chain is None and record["key"] not in task_keys:
                    seed_record.clear()
                    seed_record.update(record)
                else:
                    done[record["key"]] = record
                    failures += not record.get("success")
                write()
                report(record)
                if chain is None:
                    for c in chain_list:
                        pending[submit(point_fn, c[0], warm)] = (c, 0)
                elif i + 1 < len(chain):
                    pending[submit(point_fn, chain[i + 1], warm)] = (chain, i + 1)
    finally:
        close()
    write(final=True)
    return [done[t["key"]] for t in tasks if t["key"] in done]
