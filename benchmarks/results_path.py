"""Where a benchmark writes its figures: ``benchmarks/results/<script>/<date>``, one folder per
script and one stem per run (``.txt``, ``.json``, ``.png`` beside each other);
benchmarks/results/README.md names the current run of each script and the claim it backs."""
from __future__ import annotations

import datetime
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def run_stem(script: str, suffix: str = "") -> Path:
    """benchmarks/results/<script>/<today><suffix> (a stem: add the extension), its folder made."""
    folder = RESULTS / script
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{datetime.date.today().isoformat()}{suffix}"
