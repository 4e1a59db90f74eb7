"""Small argument checks shared by :mod:`plant.loop` and :mod:`plant.realize`.

Each raises ValueError naming the parameter and what is allowed (plant never imports avc; the avc
layer turns it into InputError).
"""
from __future__ import annotations

import numpy as np

_KINDS = ("disp", "vel", "acc")


def _index(name, names, n, what) -> int:
    if isinstance(name, (bool, np.bool_)):
        raise ValueError(f"{what} must be a name or an index, got {name!r}")
    if isinstance(name, (int, np.integer)):
        if 0 <= int(name) < n:
            return int(name)
        raise ValueError(f"{what} index {int(name)} out of range 0..{n - 1}")
    if isinstance(name, str) and name in names:
        return names.index(name)
    raise ValueError(f"unknown {what} {name!r}; expected one of {list(names)} or an index 0..{n - 1}")


def _names(names, n, param) -> tuple:
    try:
        t = tuple(names)
    except TypeError:
        raise ValueError(f"{param}: expected a sequence of {n} str, got {names!r}") from None
    if len(t) != n or not all(isinstance(s, str) and s for s in t):
        raise ValueError(f"{param}: expected {n} non-empty str, got {t!r}")
    if len(set(t)) != n:
        raise ValueError(f"{param}: names must be unique, got {t!r}")
    return t


def _positive_finite(x, param) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{param}: expected a positive finite number, got {x!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{param}: expected a positive finite number, got {x!r}")
    return v


def _int_at_least(x, param, lo) -> int:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or x < lo:
        raise ValueError(f"{param}: expected an int >= {lo}, got {x!r}")
    return int(x)


def _real_array(x, param, ndim) -> np.ndarray:
    try:
        arr = np.asarray(x)
    except Exception:  # noqa: BLE001 - anything numpy cannot take
        raise ValueError(f"{param}: expected a real {ndim}-D array") from None
    if np.iscomplexobj(arr):
        raise ValueError(f"{param}: expected real numbers, got complex")
    try:
        arr = np.ascontiguousarray(arr, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{param}: expected a real {ndim}-D array of numbers") from None
    if arr.ndim != ndim:
        raise ValueError(f"{param}: expected a {ndim}-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{param}: contains NaN or inf")
    return arr


def _check_kind(kind, param):
    if kind not in _KINDS:
        raise ValueError(f"{param}: output kind must be one of {list(_KINDS)}, got {kind!r}")


def _resolve(sel, param, names, n, what) -> tuple:
    if sel is None:
        sel = ()
    if isinstance(sel, (str, int, np.integer)):
        sel = (sel,)
    try:
        idx = tuple(_index(s, names, n, what) for s in sel)
    except ValueError as exc:
        raise ValueError(f"{param}: {exc}") from None
    except TypeError:
        raise ValueError(f"{param}: expected a sequence of {what} names or indices, got {sel!r}") from None
    if len(set(idx)) != len(idx):
        raise ValueError(f"{param}: an {what} is listed twice in {list(sel)}")
    return idx


def _default_actuators(dist, act, inames, n_in):
    """Roles with the default actuators (every input that is not a disturbance input)."""
    dist = () if dist is None else dist
    if act is None:
        names = _names(inames, n_in, "input_names")
        d_idx = _resolve(dist, "disturbance_inputs", names, n_in, "input")
        act = tuple(k for k in range(n_in) if k not in d_idx)
    return dist, act
