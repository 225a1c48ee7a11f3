"""CasADi functions as compiled C, cached on disk by the hash of their generated source.

The optimizer's point functions (model, Jacobian, Hessian at one grid node) run thousands of
times per solve; as C they are several times faster than CasADi's SX virtual machine. Compiling
takes seconds, so the shared library is kept in a cache (``$EVTOL_CACHE_DIR``, else
``$XDG_CACHE_HOME/evtol-transition``, else ``~/.cache/evtol-transition``) keyed by a hash of the
C source: the same model compiles once per machine, a fresh process only loads it. Without a C
compiler (or with ``EVTOL_NO_COMPILE=1``) the functions run uncompiled, with the same results.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from .io import cache_dir

COMPILE_FLAGS = ["-O2", "-fPIC", "-shared"]


def compiler() -> str | None:
    if os.environ.get("EVTOL_NO_COMPILE") == "1":
        return None
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def compiled_library(functions: list[ca.Function], name: str) -> Path | None:
    """Path of the shared library holding the given functions as C (built now if not cached),
    or None without a C compiler."""
    cc = compiler()
    if cc is None:
        return None
    directory = cache_dir()
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for fn in functions:
            generator.add(fn)
        generator.generate(tmp + os.sep)
        source = Path(tmp, f"{name}.c")
        digest = hashlib.sha256(source.read_bytes() + " ".join(COMPILE_FLAGS).encode()).hexdigest()[:16]
        library = directory / f"{name}_{digest}.so"
        if not library.exists():
            partial = Path(tmp, library.name)
            result = subprocess.run([cc, *COMPILE_FLAGS, str(source), "-o", str(partial), "-lm"],
                                    capture_output=True, text=True)
            if result.returncode != 0:
                raise RuntimeError(f"compiling {name} failed: {result.stderr[-2000:]}")
            os.replace(partial, library)     # atomic: a half-written library never looks complete
    return library


def compiled(functions: list[ca.Function], name: str) -> list[ca.Function]:
    """The given functions, loaded from one compiled library (uncompiled without a compiler)."""
    library = compiled_library(functions, name)
    if library is None:
        return functions
    return [ca.external(fn.name(), str(library)) for fn in functions]
