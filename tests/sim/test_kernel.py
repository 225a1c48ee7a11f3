"""The compiled simulator step (Newton on the BEM angles) integrates the same model as the
bracketed numeric step; unconverged steps fall back."""
import numpy as np

from evtol_planner.model.aircraft import hover_trim
from evtol_planner.sim.simulator import Simulator


def test_compiled_step_matches_numeric_step(default_aircraft):
    ac = default_aircraft
    omega, _, _ = hover_trim(ac)
    runs = {}
    for compiled in (True, False):
        sim = Simulator(ac, step_s=1 / 200, compiled=compiled)
        for k in range(80):
            # a transition-like ramp: lift rotors slowing, cruise rotor spinning up
            sim.set_rotor_speeds([omega * (1 - k / 400), omega * (1 - k / 380), 60.0 + k])
            sim.step()
        runs[compiled] = (sim.sim.state.copy(), sim.sim.energy_j, sim.fallback_steps, sim.last_outputs)
    (x_c, e_c, fallbacks, out_c), (x_n, e_n, _, out_n) = runs[True], runs[False]
    print("state rel diff", np.abs(x_c - x_n) / (np.abs(x_n) + 1e-3), "fallbacks", fallbacks)
    assert np.all(np.abs(x_c - x_n) <= 1e-9 * (np.abs(x_n) + 1e-3))   # measured ≤ 4e-11
    assert abs(e_c - e_n) <= 1e-9 * e_n
    assert fallbacks <= 5                       # Newton from the previous stage converges
    assert np.allclose(out_c.rotor_power_w, out_n.rotor_power_w, rtol=1e-6)
    assert x_n[0] > 0.5                          # the check is not vacuous: the aircraft moved


def test_unconverged_newton_falls_back(default_aircraft):
    """A setpoint jump far from the warm-start angles: the step is redone numerically."""
    ac = default_aircraft
    sim = Simulator(ac, step_s=1 / 200)
    sim.set_rotor_speeds([100.0, 100.0, 0.0])
    sim.step()
    sim.step()
    before = sim.fallback_steps
    sim.set_rotor_speeds([5.0, 300.0, 350.0])
    sim.step()
    assert sim.fallback_steps == before + 1
    assert np.all(np.isfinite(sim.sim.state))


def test_setpoints_apply_at_their_plan_time():
    from evtol_planner.sim.setpoints import SetpointSchedule
    s = SetpointSchedule()
    assert s.due(0.0) is None                 # nothing yet
    s.push(0.0, [10.0], sim_time_s=5.0)       # stream starts: plan 0 ↔ sim 5
    assert s.due(5.0) == [10.0]               # nothing queued after it: held
    s.push(0.02, [20.0], sim_time_s=5.001)    # arrives early (sim not there yet)
    assert np.allclose(s.due(5.01), [15.0])   # halfway between the 5.00 and 5.02 samples
    s.push(0.04, [40.0], sim_time_s=5.05)     # arrives late
    assert np.allclose(s.due(5.05), [40.0])   # both due: the newest, then held
    s.push(6.0, [60.0], sim_time_s=8.9)       # queued ahead: due at sim 11.0
    s.push(0.0, [1.0], sim_time_s=9.0)        # plan time went back: a new stream re-anchors
    s.push(0.5, [2.0], sim_time_s=9.1)
    assert np.allclose(s.due(9.25), [1.5]) and np.allclose(s.due(9.6), [2.0])
    assert np.allclose(s.due(11.0), [2.0])    # the old stream's queued 60 is not flown
    s.push(-1.0, [7.0], sim_time_s=12.0)      # unscheduled: due on arrival
    assert np.allclose(s.due(12.0), [7.0])


def test_local_spline_pieces_are_the_table_spline(default_aircraft):
    """The kernel's polar (three knot intervals as power series about their midpoints) equals
    scipy's spline to rounding anywhere inside the pieces, and the margin says where that holds."""
    from evtol_planner.model.airfoil import LocalPiecesPolar
    from evtol_planner.model.backend import NUMPY
    polar = default_aircraft.cruise_rotor.airfoil
    rng = np.random.default_rng(3)
    centre = np.concatenate([rng.uniform(-np.pi, np.pi, 500), polar._piece_table()[0]])   # knots too
    pieces = LocalPiecesPolar(tuple(polar.local_pieces(centre)), polar.alpha_range_rad)
    for shift in (0.0, 0.01, -0.03):
        alpha = centre + shift
        inside = pieces.margin(alpha, NUMPY) >= 0
        cl, cd = pieces.coefficients(alpha, NUMPY)
        cl_ref, cd_ref = polar.coefficients(alpha, NUMPY)
        assert np.max(np.abs(cl - cl_ref)[inside]) < 1e-12 and np.max(np.abs(cd - cd_ref)[inside]) < 1e-12
        assert inside.mean() > 0.5
    far = centre + 0.5                       # beyond three intervals: flagged, and indeed wrong
    outside = pieces.margin(far, NUMPY) < 0
    assert outside.mean() > 0.5
    assert np.max(np.abs(pieces.coefficients(far, NUMPY)[0] - polar.coefficients(far, NUMPY)[0])[outside]) > 1e-3


def test_compiled_steps_through_bem_folds(default_aircraft):
    """Accelerating from hover with the cruise rotor at 120 rad/s, inboard cruise-rotor
    sections pass folds of the stalling polar's BEM residual (a root pair vanishes; measured
    near steps 139, 199, 363, 374, 447). The compiled path must notice (Newton does not
    converge), re-seed on the canonical root, and continue; single steps and batches fly the
    same. No step falls back to numeric RK4: at step 450 a station at 0.40 R sits on a double
    root (dR/dφ ≈ 0) that vanishes within the step, where only the re-seed in the root's cell
    one step ahead converges. Against the bracketed numeric model: identical (≤ 1e-9) until the
    first fold; there the numeric scan (0.016 rad cells) misses a root pair closer than a cell
    and jumps a few steps early while the kernel follows the root until it vanishes, so after
    2.4 s the speeds differ by a stated bound (measured 0.15 %)."""
    ac = default_aircraft
    omega, _, _ = hover_trim(ac)
    speeds = np.tile([omega, omega, 120.0], (480, 1))
    numeric = Simulator(ac, step_s=1 / 200, compiled=False)
    single = Simulator(ac, step_s=1 / 200)
    batched = Simulator(ac, step_s=1 / 200)
    for k, s in enumerate(speeds):
        numeric.set_rotor_speeds(s)
        numeric.step()
        single.set_rotor_speeds(s)
        single.step()
        if k == 74:
            x_n = numeric.sim.state
            assert np.all(np.abs(single.sim.state - x_n) <= 1e-9 * (np.abs(x_n) + 1e-2))
    for k in range(0, len(speeds), 16):
        batched.step_many(speeds[k:k + 16])
    assert np.all(np.abs(batched.sim.state - single.sim.state) <= 1e-9 * (np.abs(single.sim.state) + 1e-3))
    assert single.reseeded_steps >= 2 and single.fallback_steps == 0 and batched.fallback_steps == 0
    assert abs(single.sim.time_s - 2.4) < 1e-9 and abs(batched.sim.time_s - 2.4) < 1e-9
    x_n, x_c = numeric.sim.state, single.sim.state
    assert x_n[0] > 7.0
    assert abs(x_c[0] / x_n[0] - 1) < 0.002 and abs(x_c[5] - x_n[5]) < 0.01


def test_a_root_that_vanishes_within_a_step_is_followed_by_the_kernel(default_aircraft):
    """Lift rotors at 101 rad/s, cruise rotor at 50: at step 457 (u 1.43 m/s) the cruise
    rotor's station at 0.26 R has its root at φ 0.443 at the step's start, and none near it
    after the step's first stage (the root pair vanishes; the next root is at 0.680). Newton
    from the start's root, or from the root's cell at the start, cannot converge; the re-seed
    in the cell of the root one step ahead does. No numeric fallback (it costs ~80 ms, over
    the node's 50 ms overrun tick), and the step lands where the bracketed numeric RK4 does."""
    ac = default_aircraft
    compiled, numeric = Simulator(ac), Simulator(ac)
    speeds = [101.0, 101.0, 50.0]
    n_lift = ac.lift_rotor.num_evaluated
    for k in range(456):
        compiled.set_rotor_speeds(speeds)
        compiled.step()
    numeric.sim, numeric.speeds = compiled.sim, np.array(speeds)
    before = compiled._phi[2 * n_lift + 1]
    compiled.step()
    numeric._numeric_step()
    assert abs(before - 0.443) < 0.005 and abs(compiled._phi[2 * n_lift + 1] - 0.680) < 0.005
    assert compiled.fallback_steps == 0 and compiled.reseeded_steps >= 1
    x_c, x_n = compiled.sim.state, numeric.sim.state
    assert np.all(np.abs(x_c - x_n) <= 1e-5 * (np.abs(x_n) + 1e-2))


def test_new_polar_pieces_always_reach_the_kernel(default_aircraft):
    """The kernel's input buffer is refreshed whenever the simulator's pieces are a new array,
    even one that CPython places at a freed array's address (an id() test would skip it: the
    same seed then flew differently in a fresh process)."""
    sim = Simulator(default_aircraft)
    kernel = sim._kernel
    sim._phi = np.full(kernel.n_phi, 0.3)
    rows = kernel.in_slices["pieces"]
    reused, last = 0, None
    for trial in range(50):
        sim._pieces = np.empty(rows.stop - rows.start)      # CPython tends to reuse the freed slot
        sim._pieces[:] = float(trial)
        reused += id(sim._pieces) == last
        last = id(sim._pieces)
        sim._load_pieces(kernel)
        assert np.all(kernel.inputs[rows] == float(trial)), trial
        sim._pieces = None          # the array is freed unless the kernel holds it
    assert reused == 0              # the kernel holds the array it copied: its address is never reused


def test_a_fresh_simulator_flies_the_same_steps(default_aircraft):
    """Determinism: the same speeds and turbulence in two fresh simulators, one after the
    other in this process, give the same states bit for bit."""
    from evtol_planner.sim.disturbances import Disturbance
    omega, _, _ = hover_trim(default_aircraft)
    speeds = np.array([[omega + 5 * np.sin(k / 20), omega - 5 * np.sin(k / 20), 60 + k / 10] for k in range(400)])
    runs = []
    for _ in range(2):
        sim = Simulator(default_aircraft, disturbance=Disturbance(turbulence="severe", seed=3))
        sim.step_many(speeds)
        runs.append(sim.sim.state.copy())
        del sim
    assert np.array_equal(runs[0], runs[1])
