"""`evtol-planner plan` then `evtol-planner simulate`, as a user runs them: exit codes, the JSON
they write, and the re-simulation's agreement with the plan; bad input names the field."""
import json
import subprocess
import sys
from pathlib import Path

from evtol_planner.config import PAPER_CODE_CONFIG

BIN = Path(sys.executable).parent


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
    simulated = run("simulate", plan_path, "--json", resim_path)
    assert simulated.returncode == 0, simulated.stderr
    assert "vs plan: energy" in simulated.stdout
    comparison = json.loads(resim_path.read_text())["comparison"]
    print(comparison)
    # the paper-code aircraft has no stall: the map is the BEM to its fit accuracy
    assert abs(comparison["energy_rel_diff"]) < 1e-3 and abs(comparison["final_speed_rel_diff"]) < 1e-3
    assert abs(comparison["final_altitude_diff_m"]) < 0.1
    # the CSV of the plan is a control history the simulator accepts as well
    from_csv = run("simulate", csv_path, "--config", PAPER_CODE_CONFIG)
    assert from_csv.returncode == 0, from_csv.stderr


def test_plan_refuses_bad_input_naming_the_field():
    too_few = run("plan", "--control-points", 3, "--quiet")
    assert too_few.returncode == 2
    assert "num_control_points" in too_few.stderr and "allowed range" in too_few.stderr
    unknown = run("plan", "--rotor-model", "nested")
    assert unknown.returncode == 2 and "--rotor-model" in unknown.stderr
