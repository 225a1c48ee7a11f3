"""Studies as sweeps of independent points: the sweep loop (process pool or Dask, incremental
JSON, resume), the paper's studies (Fig 5 refinement, Fig 6 disk loading) and the closed-loop
Monte Carlo (robustness)."""
