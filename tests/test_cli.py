"""`evtol-planner plan` then `evtol-planner simulate`, as a user runs them: exit codes, the JSON
they write, and the re-simulation's agreement with the plan; bad input names the field."""
import json
import math
import subprocess

import numpy as np
import pytest
from helpers import DATA, BIN, RESIM_TOL, RESIM_TOL_COARSE

from evtol_planner.config import PAPER_CODE_CONFIG


def run(*args):
    return subprocess.run([str(BIN / "evtol-planner"), *map(str, args)], capture_output=True, text=True, timeout=600)


def test_plan_then_simulate_round_trip(tmp_path):
    plan_path, resim_path, csv_path = tmp_path / "plan.json", tmp_path / "resim.json", tmp_path / "plan.csv"
    planned = run("plan", "--config", PAPER_CODE_CONFIG, "--control-points", 5, "--intervals", 30,
                  "--json", plan_path, "--csv", csv_path, "--quiet")
    assert planned.returncode == 0, planned.stderr
    assert "total energy E" in planned.stdout and "Solve_Succeeded" in planned.stdout
    plan = json.loads(plan_path.read_text())
    assert plan["rotor_model"] == "map" and plan["transcription"] == "collocation" and plan["intervals"] == 30
    assert plan["solver"]["status"] == "Solve_Succeeded"
    assert len(plan["time_s"]) == 61 and len(plan["control_points"]["cruise"]) == 5   # Hermite–Simpson points
    assert plan["final_speed_m_s"] >= 45.0 - 1e-6
    simulated = run("simulate", plan_path, "--json", resim_path, "--rtol", RESIM_TOL["rtol"])
    assert simulated.returncode == 0, simulated.stderr
    assert "vs plan: energy" in simulated.stdout and "rtol 1e-07" in simulated.stdout
    comparison = json.loads(resim_path.read_text())["comparison"]
    print(comparison)
    # the paper-code aircraft has no stall: the map is the BEM to its fit accuracy
    assert abs(comparison["energy_rel_diff"]) < 1e-3 and abs(comparison["final_speed_rel_diff"]) < 1e-3
    assert abs(comparison["final_altitude_diff_m"]) < 0.1
    # the CSV of the plan is a control history the simulator accepts as well
    from_csv = run("simulate", csv_path, "--config", PAPER_CODE_CONFIG, "--rtol", RESIM_TOL_COARSE["rtol"])
    assert from_csv.returncode == 0, from_csv.stderr
    refused = run("simulate", csv_path, "--rtol", 0.1)
    assert refused.returncode == 2 and "--rtol" in refused.stderr and "[1e-12, 1e-3]" in refused.stderr


def test_plan_refuses_bad_input_naming_the_field():
    too_few = run("plan", "--control-points", 3, "--quiet")
    assert too_few.returncode == 2
    assert "num_control_points" in too_few.stderr and "allowed range" in too_few.stderr
    unknown = run("plan", "--transcription", "nested")
    assert unknown.returncode == 2 and "--transcription" in unknown.stderr and "invalid choice" in unknown.stderr


APC = DATA / "apc10x5" / "apc_10x5.yaml"


def test_rotor_cli_reports_the_bem_loads_and_their_coefficients():
    """`evtol-planner rotor --json` at 5400 rpm, 0 and 5 m/s: the loads of bem.rotor_loads at
    Ω = 5400·π/30 = 565.49 rad/s and sea-level ρ = 1.225, and the coefficients written out
    by hand from them (n = 90 rev/s, D = 0.254 m): CT = T/(ρn²D⁴), CP = P/(ρn³D⁵), η = TV/P."""
    from evtol_planner.config import load_rotor
    from evtol_planner.model.bem import rotor_loads
    out = run("rotor", APC, "--rpm", 5400, "--axial-speed-m-s", 0, 5, "--json")
    assert out.returncode == 0, out.stderr
    records = json.loads(out.stdout)
    rotor = load_rotor(APC)
    assert [(r["rpm"], r["axial_speed_m_s"]) for r in records] == [(5400.0, 0.0), (5400.0, 5.0)]
    n, d, rho = 90.0, 0.254, 1.225
    for r in records:
        loads = rotor_loads(rotor, 565.4866776461628, r["axial_speed_m_s"], rho)
        assert r["thrust_n"] == pytest.approx(float(loads.thrust_n), rel=1e-6)
        assert r["power_w"] == pytest.approx(float(loads.power_w), rel=1e-6)
        assert r["ct"] == pytest.approx(r["thrust_n"] / (rho * n**2 * d**4), rel=1e-3)
        assert r["cp"] == pytest.approx(r["power_w"] / (rho * n**3 * d**5), rel=1e-3)
    assert records[0]["efficiency"] == 0.0
    assert records[1]["efficiency"] == pytest.approx(records[1]["thrust_n"] * 5.0 / records[1]["power_w"], rel=1e-12)
    bad = run("rotor", APC, "--rpm", 5400, "--density-kg-m3", -1.0)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_rotor_cli_in_edgewise_flow_reports_h_force_and_induced_velocity():
    """`rotor --edgewise-speed-m-s 0 10`: every point carries thrust_n, torque_nm, power_w,
    h_force_n and induced_velocity_m_s (the edgewise model's, edgewise.py); at 0 the axial
    BEM's loads exactly and no H-force; at 10 m/s the values of edgewise_rotor_loads. A
    negative edgewise speed is refused naming the flag and its range."""
    from evtol_planner.config import load_rotor
    from evtol_planner.model.bem import rotor_loads
    from evtol_planner.model.atmosphere import density_kg_m3
    from evtol_planner.model.edgewise import edgewise_rotor_loads
    out = run("rotor", APC, "--rpm", 5400, "--axial-speed-m-s", 2, "--edgewise-speed-m-s", 0, 10, "--json")
    assert out.returncode == 0, out.stderr
    records = json.loads(out.stdout)
    rotor, omega = load_rotor(APC), 5400 * math.pi / 30
    keys = {"thrust_n", "torque_nm", "power_w", "h_force_n", "induced_velocity_m_s", "ct", "cq", "cp", "efficiency",
            "rpm", "axial_speed_m_s", "edgewise_speed_m_s", "advance_ratio", "converged"}
    assert all(keys <= set(r) for r in records) and [r["edgewise_speed_m_s"] for r in records] == [0.0, 10.0]
    rho = float(density_kg_m3(0.0))      # the CLI's default, ISA sea level
    axial = rotor_loads(rotor, omega, 2.0, rho)
    assert records[0]["thrust_n"] == pytest.approx(float(axial.thrust_n), rel=1e-12)
    assert records[0]["h_force_n"] == pytest.approx(0.0, abs=1e-12)
    edge = edgewise_rotor_loads(rotor, omega, 2.0, 10.0, rho)
    assert records[1]["h_force_n"] == pytest.approx(float(edge.h_force_n), rel=1e-9) and records[1]["h_force_n"] > 0
    assert records[1]["induced_velocity_m_s"] == pytest.approx(float(edge.induced_velocity_m_s), rel=1e-9)
    assert records[1]["advance_ratio"] == pytest.approx(10.0 / (omega * 0.127), rel=1e-12)
    bad = run("rotor", APC, "--rpm", 5400, "--edgewise-speed-m-s", -1)
    assert bad.returncode == 2 and "--edgewise-speed-m-s" in bad.stderr and "[0, 1000]" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_plan_plot_writes_a_complete_png(tmp_path):
    """`plan --plot`: a PNG of the Fig 3/4 panels (its signature and header read back), written
    atomically (no temporary file left beside it)."""
    import struct
    path = tmp_path / "fig.png"
    out = run("plan", "--config", PAPER_CODE_CONFIG, "--intervals", 20, "--plot", path, "--quiet")
    assert out.returncode == 0, out.stderr
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width > 800 and height > 600 and len(data) > 50_000
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_uncompiled_functions_give_the_same_plan(paper_aircraft, monkeypatch, tmp_path):
    """EVTOL_NO_COMPILE=1 (CasADi's virtual machine instead of the compiled C, in an empty
    cache): the same optimum to 1e-9 and the same IPOPT iterations."""
    from evtol_planner.ocp.problem import TransitionProblem
    from evtol_planner.request import PlanRequest, resolve_request
    req = resolve_request(PlanRequest(num_control_points=6, intervals=20), paper_aircraft)
    compiled = TransitionProblem(paper_aircraft, 6, "collocation", 20).solve(req)
    monkeypatch.setenv("EVTOL_NO_COMPILE", "1")
    monkeypatch.setenv("EVTOL_CACHE_DIR", str(tmp_path))
    plain = TransitionProblem(paper_aircraft, 6, "collocation", 20).solve(req)
    assert not list(tmp_path.glob("*.so"))                       # nothing was compiled
    assert plain.iterations == compiled.iterations
    assert plain.energy_j == pytest.approx(compiled.energy_j, rel=1e-9)
    assert np.allclose(plain.control_points_rad_s, compiled.control_points_rad_s, rtol=1e-7, atol=1e-6)


def test_every_flag_and_argument_has_help_text():
    import argparse
    from evtol_planner.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {action.option_strings or action.dest}"
               for name, parser in sub.choices.items() for action in parser._actions
               if not isinstance(action, argparse._HelpAction) and not (action.help or "").strip()]
    assert missing == []
    assert set(sub.choices) == {"plan", "simulate", "rotor", "trim", "run", "info", "rerun", "recover", "replay", "study"}
