"""The Dymos peer benchmark (benchmarks/peer_dymos.py) on a coarse grid: Dymos solves the
nominal transition with the project's own model in its ODE, and its optimum re-simulates
through ``evtol-planner simulate`` (full BEM) to the energy Dymos reports, within 1 %."""
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import RESIM_TOL_COARSE

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))


def test_ode_partials_are_the_casadi_jacobian(default_aircraft):
    """The component's exact partials against central differences of its own outputs."""
    import peer_dymos as P
    fn = P.point_function(default_aircraft)
    x = np.array([20.0, -0.5, 0.05, 0.01, 100.0, 100.0])
    om = np.array([80.0, 75.0, 180.0])
    y, jac = (np.asarray(v) for v in fn(x, om))
    v0 = np.concatenate([x, om])
    step = 1e-6 * np.maximum(1.0, np.abs(v0))
    fd = np.stack([(np.asarray(fn((v0 + s * e)[:6], (v0 + s * e)[6:])[0]) -
                    np.asarray(fn((v0 - s * e)[:6], (v0 - s * e)[6:])[0])).ravel() / (2 * s)
                   for s, e in zip(step, np.eye(9))], axis=1)
    assert np.abs(jac - fd).max() <= 1e-5 * np.abs(fd).max()
    assert y[6] > 0 and np.all(np.isfinite(y))          # total power drawn


def test_dymos_optimum_resimulates_to_its_own_energy(default_aircraft, tmp_path):
    import peer_dymos as P
    row = P.solve_dymos(default_aircraft, "radau", segments=8, maxiter=300, workdir=tmp_path,
                        resim_rtol=RESIM_TOL_COARSE["rtol"])
    print({k: row[k] for k in ("iterations", "message", "energy_j", "resim_energy_j", "resim_final_speed_m_s",
                               "resim_final_h_m", "solve_s")})
    assert row["iterations"] > 10
    assert row["resim_energy_j"] == pytest.approx(row["energy_j"], rel=0.01)
    assert row["resim_final_speed_m_s"] == pytest.approx(default_aircraft.mission.final_speed_m_s, rel=0.02)
