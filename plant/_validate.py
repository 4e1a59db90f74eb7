"""Role and name checks shared by :mod:`plant.loop` and :mod:`plant.realize`.

Each raises :class:`plant.errors.PlantInputError` (or PlantTypeError) naming the parameter and what
is allowed; the general checks (counts, numbers, arrays) are :data:`plant.checks.CHECK`.
"""
from __future__ import annotations

import numpy as np

from plant.checks import CHECK
from plant.errors import PlantInputError, PlantTypeError

_KINDS = ("disp", "vel", "acc")


def _index(name, names, n, what, param=None) -> int:
    """The index of ``name`` (a name in ``names`` or an index 0..n-1); messages start with ``param``."""
    p = param or what
    if isinstance(name, (bool, np.bool_)):
        raise PlantTypeError(f"{p}: {what} must be a name or an index, got {name!r}", parameter=p)
    if isinstance(name, (int, np.integer)):
        if 0 <= int(name) < n:
            return int(name)
        raise PlantInputError(f"{p}: {what} index {int(name)} out of range 0..{n - 1}", parameter=p)
    if isinstance(name, str) and name in names:
        return names.index(name)
    if not isinstance(name, str):
        raise PlantTypeError(f"{p}: {what} must be a name or an index, got {name!r}", parameter=p)
    raise PlantInputError(f"{p}: unknown {what} {name!r}; expected one of {list(names)} or an index 0..{n - 1}",
                          parameter=p)


def _names(names, n, param) -> tuple:
    if isinstance(names, str):
        raise PlantTypeError(f"{param}: expected a sequence of {n} str, got {names!r}", parameter=param)
    try:
        t = tuple(names)
    except TypeError:
        raise PlantTypeError(f"{param}: expected a sequence of {n} str, got {names!r}", parameter=param) from None
    if len(t) != n or not all(isinstance(s, str) and s for s in t):
        raise PlantInputError(f"{param}: expected {n} non-empty str, got {t!r}", parameter=param)
    if len(set(t)) != n:
        raise PlantInputError(f"{param}: names must be unique, got {t!r}", parameter=param)
    return t


def _positive_finite(x, param) -> float:
    return CHECK.number(x, param, 0.0, lo_open=True)


def _int_at_least(x, param, lo) -> int:
    return CHECK.count(x, param, lo)


def _real_array(x, param, ndim) -> np.ndarray:
    return CHECK.real_array(x, param, ndim)


def _check_kind(kind, param):
    if kind not in _KINDS:
        raise PlantInputError(f"{param}: output kind must be one of {list(_KINDS)}, got {kind!r}", parameter=param)


def _resolve(sel, param, names, n, what) -> tuple:
    if sel is None:
        sel = ()
    if isinstance(sel, (str, int, np.integer)):
        sel = (sel,)
    try:
        idx = tuple(_index(s, names, n, what, param) for s in sel)
    except TypeError as exc:
        if getattr(exc, "parameter", None):
            raise
        raise PlantTypeError(f"{param}: expected a sequence of {what} names or indices, got {sel!r}",
                             parameter=param) from None
    if len(set(idx)) != len(idx):
        raise PlantInputError(f"{param}: an {what} is listed twice in {list(sel)}", parameter=param)
    return idx


def _default_actuators(dist, act, inames, n_in):
    """Roles with the default actuators (every input that is not a disturbance input)."""
    dist = () if dist is None else dist
    if act is None:
        names = _names(inames, n_in, "input_names")
        d_idx = _resolve(dist, "disturbance_inputs", names, n_in, "input")
        act = tuple(k for k in range(n_in) if k not in d_idx)
    return dist, act
