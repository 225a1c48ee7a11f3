"""Files the project writes: atomic writes (a half-written file never looks complete), JSON
without NaN, and the on-disk cache folder of compiled functions and rotor maps. Neutral: no
physics, no CasADi, no ROS."""
from __future__ import annotations

import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


def cache_dir() -> Path:
    """``$EVTOL_CACHE_DIR``, else ``$XDG_CACHE_HOME/evtol-transition``, else
    ``~/.cache/evtol-transition``."""
    if os.environ.get("EVTOL_CACHE_DIR"):
        return Path(os.environ["EVTOL_CACHE_DIR"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "evtol-transition"


@contextmanager
def atomic_path(path, suffix=".part"):
    """Yields a temporary path in ``path``'s folder; on success it is renamed onto ``path``,
    on failure removed. Readers see the old file or the whole new one, never a part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)     # mkstemp makes 0600; a result file is for everyone to read
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str):
    """Writes ``text`` to ``path`` atomically (``atomic_path``)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def json_clean(obj):
    """JSON has no NaN/inf: they are written as null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    return obj


def write_json(obj, path):
    """``obj`` as indented JSON (NaN/inf as null), written atomically."""
    atomic_write_text(path, json.dumps(json_clean(obj), indent=1))
