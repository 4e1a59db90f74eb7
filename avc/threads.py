"""How many threads numpy/scipy linear algebra may use (BLAS, LAPACK, OpenMP), through threadpoolctl.

A busy two-core machine is the normal case for avc: the command line, the studies and the sweep
workers run their linear algebra on ONE thread unless asked (``AVC_BLAS_THREADS=n`` in the
environment, or :func:`blas_threads`); the sample loops are numba and single-threaded anyway. One
thread also makes every result independent of the machine's core count (a multi-threaded BLAS sums
in a different order). Call :func:`single_threaded` as a decorator on an entry point.
"""
from __future__ import annotations

import functools
import os
from contextlib import contextmanager

ENV = "AVC_BLAS_THREADS"


def default_threads() -> int:
    """The thread count: ``AVC_BLAS_THREADS`` if set (a whole number >= 1), else 1."""
    v = os.environ.get(ENV, "").strip()
    if not v:
        return 1
    try:
        n = int(v)
    except ValueError:
        from avc.errors import InputError

        raise InputError(f"{ENV} must be a whole number >= 1, got {v!r}") from None
    if n < 1:
        from avc.errors import InputError

        raise InputError(f"{ENV} must be a whole number >= 1, got {v!r}")
    return n


@contextmanager
def blas_threads(n: int | None = None):
    """Limit BLAS/OpenMP thread pools to ``n`` threads (default :func:`default_threads`) inside the block."""
    from plant._blas import limited

    with limited(default_threads() if n is None else int(n)):
        yield


def single_threaded(fn):
    """Decorator: run ``fn`` with the default thread limit (nested calls keep the outer limit)."""
    @functools.wraps(fn)
    def wrapper(*a, **k):
        if getattr(_state, "depth", 0):
            return fn(*a, **k)
        _state.depth = 1
        try:
            with blas_threads():
                return fn(*a, **k)
        finally:
            _state.depth = 0
    return wrapper


class _State:
    depth = 0


_state = _State()
