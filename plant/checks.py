"""Argument checks at a public function's edge, written once for plant and avc.

A :class:`Checker` raises its ``value_error`` class for a wrong value and its ``type_error`` class
for a wrong type, with ``parameter`` set and the message starting ``"<parameter>: "``. plant uses
:data:`CHECK` (PlantInputError / PlantTypeError); avc builds its own Checker on the same code with
its AvcError classes (:mod:`avc.checks`), so the rules are the same on both sides.

The rules: a count is an integer (anything ``operator.index`` takes, numpy integers included, not a
bool and not 1.5); a flag is a bool; a seed a non-negative integer below 2**63; a rate positive,
finite and within :data:`FS_HZ_RANGE`; a signal a finite real array (N,) or (N, n_columns).
"""
from __future__ import annotations

import math
import operator

import numpy as np

from plant.errors import PlantInputError, PlantTypeError

FS_HZ_RANGE = (1.0, 1.0e7)     # sample rates [Hz] a vibration-control loop plausibly runs at
SEED_MAX = 2 ** 63 - 1         # numpy's generators take more, but a seed is offset and stored as int64


class Checker:
    """The checks; ``value_error`` and ``type_error`` take ``(message, parameter=...)``."""

    def __init__(self, value_error, type_error):
        self.value_error = value_error
        self.type_error = type_error

    def _value(self, param, what):
        return self.value_error(f"{param}: {what}", parameter=param)

    def _type(self, param, what):
        return self.type_error(f"{param}: {what}", parameter=param)

    def count(self, x, param: str, lo: int = 1, hi: int | None = None) -> int:
        """An integer in lo..hi (hi None: no upper bound)."""
        rng = f">= {lo}" if hi is None else f"in {lo}..{hi}"
        if isinstance(x, (bool, np.bool_)):
            raise self._type(param, f"expected an integer {rng}, got {x!r}")
        try:
            v = operator.index(x)
        except TypeError:
            raise self._type(param, f"expected an integer {rng}, got {x!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise self._value(param, f"expected an integer {rng}, got {v}")
        return int(v)

    def flag(self, x, param: str) -> bool:
        if not isinstance(x, (bool, np.bool_)):
            raise self._type(param, f"expected True or False, got {x!r}")
        return bool(x)

    def seed(self, x, param: str = "seed") -> int:
        return self.count(x, param, 0, SEED_MAX)

    def number(self, x, param: str, lo=None, hi=None, lo_open=False, hi_open=False, allow_inf=False,
               unit: str = "") -> float:
        """A real number within [lo, hi] (open ends as asked); NaN never, +-inf only with allow_inf."""
        u = f" {unit}" if unit else ""
        rng = _range_text(lo, hi, lo_open, hi_open)
        if isinstance(x, (bool, np.bool_, str, bytes)) or isinstance(x, (complex, np.complexfloating)):
            raise self._type(param, f"expected a real number{(' ' + rng) if rng else ''}{u}, got {x!r}")
        try:
            v = float(x)
        except (TypeError, ValueError):
            raise self._type(param, f"expected a real number{(' ' + rng) if rng else ''}{u}, got {x!r}") from None
        except OverflowError:             # an integer beyond the float range (10**400)
            raise self._value(param, f"expected a finite number{(' ' + rng) if rng else ''}{u}, got an integer "
                                     f"of {len(str(abs(int(x))))} digits") from None
        bad = math.isnan(v) or (math.isinf(v) and not allow_inf)
        if not bad and lo is not None:
            bad = v <= lo if lo_open else v < lo
        if not bad and hi is not None:
            bad = v >= hi if hi_open else v > hi
        if bad:
            kind = "a number" if allow_inf else "a finite number"
            raise self._value(param, f"expected {kind}{(' ' + rng) if rng else ''}{u}, got {x!r}")
        return v

    def rate_hz(self, x, param: str = "fs_hz") -> float:
        lo, hi = FS_HZ_RANGE
        return self.number(x, param, lo, hi, unit="Hz")

    def choice(self, x, param: str, choices) -> str:
        if not isinstance(x, str):
            raise self._type(param, f"expected one of {', '.join(map(str, choices))}, got {x!r}")
        if x not in choices:
            raise self._value(param, f"expected one of {', '.join(map(str, choices))}, got {x!r}")
        return x

    def real_array(self, x, param: str, ndim=None, noun: str = "entry") -> np.ndarray:
        """A finite real float array (``ndim`` an int or a tuple of allowed ndims; ``noun`` names an
        element in the message)."""
        if isinstance(x, (str, bytes, dict, set)):
            raise self._type(param, f"expected an array of real numbers, got {type(x).__name__}")
        try:
            arr = np.asarray(x)
        except Exception:  # noqa: BLE001 - ragged lists and objects numpy cannot take
            raise self._type(param, "expected an array of real numbers") from None
        if arr.dtype == object or arr.dtype.kind in "USVMm":
            raise self._type(param, f"expected an array of real numbers, got dtype {arr.dtype}")
        if np.iscomplexobj(arr):
            raise self._value(param, "expected real numbers, got complex")
        arr = np.ascontiguousarray(arr, dtype=float)
        if ndim is not None:
            dims = (ndim,) if isinstance(ndim, int) else tuple(ndim)
            if arr.ndim not in dims:
                want = " or ".join(f"{d}-D" for d in dims)
                raise self._value(param, f"expected a {want} array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise self._value(param, f"every {noun} must be finite, got NaN or inf")
        return arr

    def signal(self, x, param: str, n_columns: int = 1, min_samples: int = 1) -> np.ndarray:
        """Samples (N,) or (N, n_columns), N >= min_samples, returned as (N, n_columns)."""
        arr = self.real_array(x, param, (1, 2), noun="sample")
        if arr.ndim == 1:
            if n_columns != 1:
                raise self._value(param, f"expected shape (N, {n_columns}) (one column per input), got {arr.shape}")
            arr = arr[:, None]
        elif arr.shape[1] != n_columns:
            raise self._value(param, f"expected shape (N,) or (N, {n_columns}), got {arr.shape}")
        if arr.shape[0] < min_samples:
            raise self._value(param, f"expected at least {min_samples} samples, got {arr.shape[0]}")
        return arr

    def frequencies_hz(self, x, param: str, fs_hz: float) -> tuple:
        """Distinct finite lines > 0 and below fs/2, as a tuple of float."""
        if x is None:
            raise self._value(param, "give the line frequencies [Hz]")
        fl = np.atleast_1d(self.real_array(x, param, (0, 1))).tolist()
        if not fl:
            raise self._value(param, "give at least one frequency [Hz]")
        if any(v <= 0 for v in fl) or len(set(fl)) != len(fl):
            raise self._value(param, f"expected distinct frequencies > 0 Hz, got {fl}")
        if any(v >= fs_hz / 2 for v in fl):
            raise self._value(param, f"every line must lie below fs/2 = {fs_hz / 2:g} Hz, got {fl}")
        return tuple(fl)


def _range_text(lo, hi, lo_open, hi_open) -> str:
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


CHECK = Checker(PlantInputError, PlantTypeError)
