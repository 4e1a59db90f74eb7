"""The argument checks at the edge of every public avc function.

The same rules as plant's (:mod:`plant.checks`, one implementation) raising avc's errors: a wrong
value raises :class:`avc.errors.InputError`, a wrong type :class:`avc.errors.InputTypeError`, each
with ``parameter`` set and the message starting ``"<parameter>: "``.
"""
from __future__ import annotations

import math

import numpy as np

from avc.errors import InputError, InputTypeError
from plant.checks import FS_HZ_RANGE, SEED_MAX, Checker  # noqa: F401 (re-exported)

CHECK = Checker(InputError, InputTypeError)

count = CHECK.count
flag = CHECK.flag
seed = CHECK.seed
number = CHECK.number
rate_hz = CHECK.rate_hz
choice = CHECK.choice
real_array = CHECK.real_array
signal = CHECK.signal
frequencies_hz = CHECK.frequencies_hz


def instance(x, param: str, cls, what: str):
    """``x`` must be an instance of ``cls`` (``what`` says how to make one)."""
    if not isinstance(x, cls):
        raise InputTypeError(f"{param}: expected {what}, got {type(x).__name__}", parameter=param)
    return x


def names(x, param: str, what: str = "names") -> tuple:
    """One str or a sequence of str, as a non-empty tuple."""
    if isinstance(x, str):
        return (x,)
    try:
        t = tuple(x)
    except TypeError:
        raise InputTypeError(f"{param}: expected a str or a sequence of str ({what}), got {x!r}",
                             parameter=param) from None
    if not t or not all(isinstance(s, str) for s in t):
        raise InputTypeError(f"{param}: expected a str or a non-empty sequence of str ({what}), got {x!r}",
                             parameter=param)
    return t


SNR_DB_RANGE = (-100.0, 300.0)   # [dB]; beyond 300 dB the noise lies below double round-off


def snr_db(x, param: str) -> float:
    """A signal-to-noise ratio [dB] in SNR_DB_RANGE, or +inf (no noise)."""
    if not isinstance(x, (bool, np.bool_, str)) and isinstance(x, (int, float, np.integer, np.floating)) \
            and x == math.inf:
        return math.inf
    return number(x, param, *SNR_DB_RANGE, unit="dB (or inf: no noise)")


def callback(x, param: str = "progress"):
    """None or a callable (a progress callback)."""
    if x is not None and not callable(x):
        raise InputTypeError(f"{param}: expected a callable or None, got {type(x).__name__}", parameter=param)
    return x


def optional(check, x, param, *args, **kwargs):
    """``check(x, param, ...)`` unless ``x`` is None (then None)."""
    return None if x is None else check(x, param, *args, **kwargs)
