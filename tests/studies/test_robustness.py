"""The robustness study: seeded draws, the records on a process pool and a Dask cluster against
direct fast-mode flights of the same seeds, the summary by hand, and bad input."""
import functools
import json

import numpy as np
import pytest

from evtol_planner import cli
from evtol_planner.studies import robustness as R
from evtol_planner.studies.sweep import run_sweep

RATE_HZ = 1.0      # re-plans per second in these flights: fewer re-plans, the same code path


def test_a_scenario_is_a_function_of_the_study_seed_and_its_index():
    # the draw of (7, 3) as recorded: a published study's scenario can be flown again, whatever
    # was drawn before it in this process and whatever numpy's global generator holds
    np.random.seed(0)
    [R.draw_scenario(7, i) for i in range(5)]
    drawn = R.draw_scenario(7, 3)
    assert (drawn["gust_direction"], drawn["turbulence"], drawn["seed"]) == ("vertical", "severe", 315874512)
    assert {k: v for k, v in drawn.items() if isinstance(v, float)} == pytest.approx(
        {"gust_m_s": 6.82523487603651, "gust_start_s": 10.672523226865867, "gust_length_s": 1.6959112996797459,
         "wind_x_m_s": 2.3126242638278836, "mass_factor": 0.9905342545128318}, rel=1e-12)
    a, b, c = R.draw_scenario(7, 3), R.draw_scenario(7, 4), R.draw_scenario(8, 3)
    assert a != b and b != c and a != c
    draws = [R.draw_scenario(1, i) for i in range(400)]
    for name, (lo, hi) in R.DRAW_RANGES.items():
        values = np.array([d[name] for d in draws])
        assert values.min() >= lo and values.max() <= hi
        assert values.min() < lo + 0.05 * (hi - lo) and values.max() > hi - 0.05 * (hi - lo)   # the whole range
    assert {d["turbulence"] for d in draws} == set(R.TURBULENCE_INTENSITIES)
    assert {d["gust_direction"] for d in draws} == set(R.GUST_DIRECTIONS)
    assert len({d["seed"] for d in draws}) == len(draws)
    # every draw is a valid disturbance whose gust ends inside the nominal transition (17.4 s)
    from evtol_planner.sim.disturbances import Disturbance
    assert all(Disturbance.from_dict(d).gust_start_s + d["gust_length_s"] < 17.0 for d in draws)


def test_the_summary_by_hand():
    def mode(speed_error, deviation, energy, ok):
        return {"final_speed_error_m_s": speed_error, "max_altitude_deviation_m": deviation, "energy_j": energy,
                "replans": 4, "failed_replans": 1, "success": ok}
    records = [{"key": f"s{i}", "success": True, "closed_loop": mode(-0.2 * i, 0.5 * i, 10.0 + i, i < 3),
                "open_loop": mode(1.0 * i, 2.0 * i, 10.0, i < 1)} for i in range(5)]
    records.append({"key": "s5", "success": False, "status": "failed: RuntimeError: x"})
    seed = {"success": True, "closed_loop": {"energy_j": 10.0}, "open_loop": {"energy_j": 8.0}}
    s = R.robustness_summary(records, seed)
    assert s["scenarios"] == 6 and s["flown"] == 5 and s["not_flown"] == {"s5": "failed: RuntimeError: x"}
    closed, opened = s["closed_loop"], s["open_loop"]
    assert closed["success_rate"] == pytest.approx(0.6) and opened["success_rate"] == pytest.approx(0.2)
    # p50 of 0, .5, 1, 1.5, 2 is 1; p95 is 1.5 + 0.8 · 0.5 (numpy's linear rule); the max 2
    assert closed["max_altitude_deviation_m"] == pytest.approx({"p50": 1.0, "p95": 1.9, "max": 2.0})
    assert closed["abs_final_speed_error_m_s"]["max"] == pytest.approx(0.8)        # |−0.2 · 4|
    # energies 10…14 against 10 J in still air: +0 … +40 %; open loop 10 J against 8 J: +25 %
    assert closed["energy_cost_vs_still_air"] == pytest.approx({"p50": 0.2, "p95": 0.38, "max": 0.4})
    assert opened["energy_cost_vs_still_air"] == pytest.approx({"p50": 0.25, "p95": 0.25, "max": 0.25})
    assert "energy_cost_vs_still_air" not in R.robustness_summary(records)["closed_loop"]


@functools.lru_cache(maxsize=1)
def _nominal():
    """The nominal plan's problem cache, request and solution (solved once for these flights)."""
    from evtol_planner.config import load_aircraft
    from evtol_planner.ocp.cache import ProblemCache
    from evtol_planner.request import PlanRequest, resolve_request
    ac = load_aircraft()
    cache = ProblemCache(ac)
    req = resolve_request(PlanRequest(), ac)
    return cache, req, cache.solve(req)


def _direct(index, seed):
    """The scenario flown directly: the flight module on the nominal plan, no study code."""
    from evtol_planner.closed_loop.flight import fly
    from evtol_planner.closed_loop.guidance import GuidanceConfig
    from evtol_planner.sim.disturbances import Disturbance
    cache, req, sol = _nominal()
    d = Disturbance(**R.draw_scenario(seed, index))
    return {mode: fly(cache, req, sol, d, GuidanceConfig(mode=mode, replan_rate_hz=RATE_HZ)).summary(req.final_speed_m_s)
            for mode in R.MODES}


def _study(tmp_path, name, scenarios, seed, **where):
    out = tmp_path / f"{name}.json"
    records = run_sweep(out_path=out, **R.sweep_arguments(scenarios, seed, replan_rate_hz=RATE_HZ), **where)
    return records, json.loads(out.read_text())


def _same_flight(record, direct):
    for mode in R.MODES:
        for key in ("final_speed_error_m_s", "max_altitude_deviation_m", "energy_j"):
            assert record[mode][key] == pytest.approx(direct[mode][key], rel=1e-9, abs=1e-9), (mode, key)
        for key in ("replans", "failed_replans", "success"):
            assert record[mode][key] == direct[mode][key], (mode, key)


def test_records_on_the_pool_and_on_dask_are_the_direct_flights_of_their_seeds(tmp_path):
    import distributed      # a pinned dependency: a missing install must fail, not skip
    pool, saved = _study(tmp_path, "pool", 3, 11, workers=2)     # the third on a worker that flew one
    assert saved["complete"] and [r["key"] for r in pool] == [f"scenario {i:04d}" for i in range(3)]
    assert all(r["success"] for r in pool), [r["status"] for r in pool]
    assert saved["seed"]["key"] == "still air" and saved["parameters"]["seed"] == 11
    assert saved["summary"]["flown"] == 3 and "energy_cost_vs_still_air" in saved["summary"]["closed_loop"]
    # the closed loop does what the open loop cannot in at least one of these draws
    assert any(r["closed_loop"]["success"] and not r["open_loop"]["success"] for r in pool)
    for r in pool[:2]:
        assert r["parameters"] == R.draw_scenario(11, r["index"])
        _same_flight(r, _direct(r["index"], 11))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        dask, _ = _study(tmp_path, "dask", 2, 11, scheduler=cluster.scheduler_address)
    assert [r["key"] for r in dask] == [r["key"] for r in pool[:2]]     # both scenarios, in order
    for a, b in zip(dask, pool[:2]):          # the same scenarios, the same flights
        _same_flight(a, {m: b[m] for m in R.MODES})
    for r in pool[2:]:
        _same_flight(r, _direct(r["index"], 11))


def test_resume_keeps_the_flown_scenarios_and_refuses_another_seed(tmp_path):
    """A file with one scenario on record: a resume to two flies only the second (a study may be
    extended); another seed is refused."""
    out = tmp_path / "r.json"
    first = run_sweep(out_path=out, workers=1, **R.sweep_arguments(1, 5, replan_rate_hz=RATE_HZ))
    again = run_sweep(out_path=out, workers=1, resume=True, **R.sweep_arguments(2, 5, replan_rate_hz=RATE_HZ))
    assert again[0]["wall_s"] == first[0]["wall_s"] and len(again) == 2 and again[1]["success"]
    code = cli.main(["study", "robustness", "--scenarios", "2", "--seed", "6", "--resume", "--json", str(out),
                     "--replan-rate-hz", str(RATE_HZ)])
    assert code == 2


def test_a_scenario_that_fails_is_recorded_with_its_reason():
    task = dict(R.robustness_tasks(1, 0)[0], disturbance={"gust_m_s": 99.0})
    record, warm = R.fly_scenario(task)
    assert not record["success"] and "gust_m_s" in record["status"] and warm is None


@pytest.mark.parametrize("argv, field", [
    (["--scenarios", "0"], "--scenarios"),
    (["--scenarios", "-3"], "--scenarios"),
    (["--resume"], "--seed"),
    (["--seed", "-1"], "--seed"),
    (["--replan-rate-hz", "0"], "replan_rate_hz"),
    (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
])
def test_bad_input_is_one_line_with_exit_2(argv, field, tmp_path, capsys, monkeypatch):
    from evtol_planner.studies import sweep
    monkeypatch.setattr(sweep, "SCHEDULER_CONNECT_TIMEOUT_S", 1.0)     # nothing listens on port 9
    code = cli.main(["study", "robustness", "--json", str(tmp_path / "x.json"), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and field in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x.json").exists()
