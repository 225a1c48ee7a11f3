"""Mutation check: injects plausible defects one at a time and shows that the suite fails on
each (a mutant the suite does not kill is a missing test). Slow (each mutant runs the tests
that guard it), so not part of `make test`:

    .venv/bin/python tests/mutants.py [NAME ...]

The checkout's tracked files are copied to a temporary folder once; each mutant edits one file
of that copy (restored afterwards) and runs the named tests there, with the copy first on the
Python path (console scripts too) and a compile cache of its own, so a mutant never touches the
checkout or the user's cache. A mutant is killed when its tests fail.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# name: (file, text, replacement, what the defect is, tests that must fail)
MUTANTS = {
    "gas-constant-1pct": ("evtol_planner/model/atmosphere.py", "GAS_CONSTANT_J_KG_K = 287.052_87",
                          "GAS_CONSTANT_J_KG_K = 289.923_4", "ISA gas constant 1 % high",
                          ["tests/model/test_dynamics.py::test_isa_density_against_the_standard_table"]),
    "no-oswald": ("evtol_planner/model/wing.py", "ops.pi * wing.aspect_ratio * wing.oswald_efficiency)",
                  "ops.pi * wing.aspect_ratio)", "induced drag without the Oswald factor",
                  ["tests/model/test_dynamics.py::test_wing_lift_and_drag_by_hand"]),
    "no-tip-loss": ("evtol_planner/model/bem.py", "    if tip_loss:\n        f_tip", "    if False:\n        f_tip",
                    "Prandtl tip loss disabled", ["tests/model/test_bem.py::test_prandtl_loss_factor_by_hand",
                                                  "tests/model/test_bem.py::test_hover_trim_of_shipped_aircraft"]),
    "gravity-1pct": ("evtol_planner/model/dynamics.py", "dw = q * u + g * cos_t", "dw = q * u + 0.99 * g * cos_t",
                     "gravity in eq 2 1 % low", ["tests/model/test_dynamics.py::test_gliding_derivative_by_hand",
                                                 "tests/ocp/test_problem.py::test_nominal_plans_are_pinned_and_the_default_one_flies_as_planned"]),
    "cruise-power-1pct": ("evtol_planner/model/dynamics.py", "return n * (rotors.power_front_w + rotors.power_rear_w) + rotors.power_cruise_w",
                          "return n * (rotors.power_front_w + rotors.power_rear_w) + 0.99 * rotors.power_cruise_w",
                          "cruise rotor power 1 % low in eq 24",
                          ["tests/ocp/test_problem.py::test_nominal_plans_are_pinned_and_the_default_one_flies_as_planned"]),
    "simpson-weight": ("evtol_planner/ocp/transcriptions.py", "[(0, -1 / 3), (1, -4 / 3), (2, -1 / 3)]",
                       "[(0, -1 / 3), (1, -1.3), (2, -1 / 3)]", "a Hermite–Simpson defect coefficient off",
                       ["tests/ocp/test_transcriptions.py::test_hermite_simpson_defects_vanish_on_cubics_and_trapezoid_on_lines"]),
    "regularization-10x": ("evtol_planner/ocp/regularization.py", "curvature_weight_j_per_rad2_s2: float = 1e-3",
                           "curvature_weight_j_per_rad2_s2: float = 1e-2", "regularization weight 10× larger",
                           ["tests/ocp/test_regularization.py::test_nominal_energy_moves_below_0_01_percent_and_r_is_reported"]),
    "recorder-drops": ("evtol_planner/telemetry/bag_writer.py", "            self._sequence += 1\n",
                       "            self._sequence += 1\n            if self._sequence % 250 == 0:\n                return\n",
                       "the recorder drops one message in 250",
                       ["tests/ros/test_recorder.py::test_nothing_lost_at_200_hz_and_clean_stop"]),
    "timeout-late": ("sim_node/node.py", "and now - self.last_setpoint_wall > self.timeout_s):",
                     "and now - self.last_setpoint_wall > 2 * self.timeout_s):", "setpoint timeout reported late",
                     ["tests/sim_node/test_sim_node.py::test_setpoint_stream_stop_is_reported_held_and_resumed"]),
    "no-power-envelope": ("evtol_planner/model/symbolic.py",
                          "upper_powers.append(torque_from_coefficient_nm(c_torque_upper, rho, s2, radius[i]) * omega[i])",
                          "upper_powers.append(torque * omega[i])", "power limits on the fitted map, not its upper curve",
                          ["tests/ocp/test_problem.py::test_resimulation_reproduces_the_plan",
                           "tests/ocp/test_problem.py::test_nominal_plans_are_pinned_and_the_default_one_flies_as_planned"]),
    "setpoints-on-arrival": ("evtol_planner/sim/setpoints.py", "        if plan_time_s < 0:                      # unscheduled: due now",
                             "        if True:                      # unscheduled: due now",
                             "the sim flies every setpoint on arrival, ignoring its plan time",
                             ["tests/sim_node/test_sim_node.py::test_setpoints_are_flown_at_their_plan_times_not_on_arrival"]),
    "restart-cap-4": ("evtol_planner/ros/run.py", "    MAX_RESTARTS = 3", "    MAX_RESTARTS = 4", "a fourth restart",
                      ["tests/ros/test_run_restarts.py::test_restart_cap_then_giving_up_and_non_restartable_children"]),
    "resume-resolves": ("evtol_planner/studies/sweep.py", "    todo = [t for t in tasks if t[\"key\"] not in done]",
                        "    todo = list(tasks)", "--resume solves every point again",
                        ["tests/studies/test_sweep.py::test_resume_from_a_partial_file_solves_only_the_missing_points"]),
    "no-geopotential": ("evtol_planner/model/atmosphere.py",
                        "    return EARTH_RADIUS_M * altitude_m / (EARTH_RADIUS_M + altitude_m)",
                        "    return altitude_m", "ISA laws on geometric altitude",
                        ["tests/model/test_dynamics.py::test_isa_density_against_the_standard_table"]),
    "replay-offset-ignored": ("evtol_planner/ros/replay.py",
                              "        first_ns = info.start_ns + int(start_offset_s * 1e9)",
                              "        first_ns = info.start_ns", "replay ignores --start-offset",
                              ["tests/ros/test_replay.py::test_replay_start_offset_and_loop"]),
    "efficiency-ke-2pct": ("evtol_planner/model/dynamics.py", "    delta_ke = 0.5 * mass_kg",
                           "    delta_ke = 0.49 * mass_kg", "kinetic energy 2 % low in η (eq 25)",
                           ["tests/ocp/test_problem.py::test_efficiency_by_hand_from_the_states"]),
    "no-tip-loss-hover": ("evtol_planner/model/bem.py", "    if tip_loss:\n        f_tip", "    if False:\n        f_tip",
                          "Prandtl tip loss disabled (against Leishman's BEMT)",
                          ["tests/model/test_bem.py::test_hover_against_leishman_bemt"]),
    "write-failure-crash": ("evtol_planner/telemetry/bag_writer.py", "        self.failed = exc.strerror or str(exc)\n",
                            "        raise exc\n", "a write error on a full disk is not handled",
                            ["tests/ros/test_recorder.py::test_a_file_that_cannot_grow_keeps_what_was_flushed_without_a_traceback"]),
    "gust-half-cosine": ("evtol_planner/model/wind.py", "(1 - np.cos(2 * np.pi * t / length_s))",
                         "(1 - np.cos(np.pi * t / length_s))", "the 1-cosine gust over half a period",
                         ["tests/model/test_wind.py::test_one_minus_cosine_gust_by_hand"]),
    "dryden-half-sigma-u": ("evtol_planner/model/wind.py", "        self.u = a * self.u + b * n0",
                            "        self.u = a * self.u + 0.5 * b * n0", "Dryden u_g driven at half its intensity",
                            ["tests/model/test_wind.py::test_dryden_turbulence_has_its_intensity_and_correlation_length"]),
    "h-force-sign": ("evtol_planner/model/edgewise.py", "h_force_n=rho * np.sum(h_be * w, axis=-1)",
                     "h_force_n=-rho * np.sum(h_be * w, axis=-1)", "the edgewise H-force along the stream",
                     ["tests/model/test_edgewise.py::test_the_h_force_opposes_the_edgewise_stream_and_grows_with_it"]),
    "no-inverter-loss": ("evtol_planner/model/powertrain.py",
                         "shaft_power_w / (powertrain.motor_efficiency * powertrain.inverter_efficiency)",
                         "shaft_power_w / powertrain.motor_efficiency", "the bus power without the inverter's loss",
                         ["tests/model/test_powertrain.py::test_powertrain_by_hand"]),
    "pitch-hold-half-damping": ("evtol_planner/model/pitch_hold.py", "2 * z * w * (pitch_rate_ref_rad_s - state[3])",
                                "z * w * (pitch_rate_ref_rad_s - state[3])", "the pitch hold's rate gain halved",
                                ["tests/ocp/test_elevator.py::test_pitch_hold_gain_from_the_tail"]),
    "clock-keeps-stale": ("evtol_planner/ros/clock_rate.py",
                          "                return                  # else the clock itself is slower",
                          "                pass                  # else the clock itself is slower",
                          "the sim-clock filter keeps the stale samples of a burst",
                          ["tests/ros/test_clock_rate.py::test_the_sims_clock_rate_survives_a_burst_of_queued_states"]),
    "tracking-moment-sign": ("evtol_planner/closed_loop/guidance.py", "b = (moment / n - a * (l1 - l2)) / (l1 + l2)",
                             "b = (-moment / n - a * (l1 - l2)) / (l1 + l2)",
                             "the tracking law's pitch moment on the wrong rotors",
                             ["tests/closed_loop/test_guidance.py::test_tracking_law_signs_by_hand"]),
}


def tracked_and_new_files() -> list[str]:
    """The checkout's files as a clone would have them, with the files not yet committed (and
    not ignored): a mutant runs against the working tree."""
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout.split()
    return [rel for rel in dict.fromkeys(out) if (ROOT / rel).is_file()]


def copy_of_checkout(target: Path) -> Path:
    for rel in tracked_and_new_files():
        (target / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, target / rel)
    return target


def run(name: str, tree: Path) -> tuple[bool, float]:
    path_rel, text, replacement, _, tests = MUTANTS[name]
    path = tree / path_rel
    original = path.read_text()
    if original.count(text) != 1:
        raise SystemExit(f"mutant {name}: the text to replace is not found exactly once in {path_rel}")
    t0 = time.perf_counter()
    try:
        path.write_text(original.replace(text, replacement))
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, EVTOL_CACHE_DIR=cache, PYTHONPATH=str(tree))
            result = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                                    cwd=tree, env=env, capture_output=True, text=True)
    finally:
        path.write_text(original)
    return result.returncode != 0, time.perf_counter() - t0


def main(names):
    names = names or list(MUTANTS)
    killed = 0
    with tempfile.TemporaryDirectory(prefix="mutants_") as tmp:
        tree = copy_of_checkout(Path(tmp))
        # the unmutated copy passes the same tests (else a "kill" would mean nothing)
        baseline = [t for n in names for t in MUTANTS[n][4]]
        env = dict(os.environ, PYTHONPATH=str(tree))
        ok = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *dict.fromkeys(baseline)],
                            cwd=tree, env=env, capture_output=True, text=True)
        if ok.returncode != 0:
            raise SystemExit("the unmutated copy fails its tests:\n" + ok.stdout[-3000:])
        for name in names:
            killed += _report(name, *run(name, tree))
    print(f"mutation score: {killed}/{len(names)} killed")
    return 0 if killed == len(names) else 1


def _report(name, dead, wall):
    print(f"{'killed  ' if dead else 'SURVIVED'} {name:20s} {MUTANTS[name][3]} ({wall:.0f} s)", flush=True)
    return dead


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
