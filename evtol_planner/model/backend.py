"""Array namespaces the physics is written over.

Every physics function takes ``ops`` and uses only its members, so one definition serves:
- ``NUMPY``: numpy arrays, stations along the last axis (simulator, CLI, re-simulation);
- ``CASADI``: CasADi SX/MX column vectors, stations along the rows (optimizer).
"""
from __future__ import annotations

import types

import numpy as np


def _np_sum_stations(x):
    return np.sum(x, axis=-1)


NUMPY = types.SimpleNamespace(
    name="numpy",
    sin=np.sin, cos=np.cos, tan=np.tan, arctan2=np.arctan2, sqrt=np.sqrt, exp=np.exp,
    arccos=np.arccos, fmax=np.maximum, fmin=np.minimum, power=np.power, fabs=np.abs,
    sum_stations=_np_sum_stations, pi=np.pi, where=np.where, arctan=np.arctan, hypot=np.hypot, mod=np.mod,
)


def _casadi_ops():
    import casadi as ca

    return types.SimpleNamespace(
        name="casadi",
        sin=ca.sin, cos=ca.cos, tan=ca.tan, arctan2=ca.atan2, sqrt=ca.sqrt, exp=ca.exp,
        arccos=ca.acos, fmax=ca.fmax, fmin=ca.fmin, power=ca.power, fabs=ca.fabs,
        sum_stations=lambda x: ca.sum1(x), pi=np.pi, where=ca.if_else, arctan=ca.atan,
        hypot=lambda a, b: ca.sqrt(a**2 + b**2), mod=lambda a, b: a - b * ca.floor(a / b),
    )


class _Lazy:
    """Imports CasADi only when the CasADi back end is first used."""

    _ns = None

    def __getattr__(self, item):
        if _Lazy._ns is None:
            _Lazy._ns = _casadi_ops()
        return getattr(_Lazy._ns, item)


CASADI = _Lazy()
