"""numba's ``njit``, with ``cache=True`` where numba can keep a cache and without it where it cannot.

numba picks a cache folder for each function as it is decorated (at import): NUMBA_CACHE_DIR, the
``__pycache__`` beside the source, then the user's cache folder (``~/.cache/numba``), each only if it
can be written. When none can (a read-only install and a home folder that cannot be written),
``njit(cache=True)`` raises "no locator available" and the import fails. :func:`njit` compiles such a
function without a cache instead (at the first call in each process) and warns once per process.
The decision is made per function, and nothing process-wide changes: numba's configuration and
locators stay numba's.

plant, controllers and avc all take their decorator from here (the one place that decides); it
imports only numba.
"""
from __future__ import annotations

import warnings

import numba

__all__ = ["CacheUnavailableWarning", "njit", "uncached"]


class CacheUnavailableWarning(UserWarning):
    """numba found no writable cache folder: kernels compile at each process's first call."""


_uncached: list = []           # qualified names of the functions compiled without a cache


def uncached() -> tuple:
    """The functions (``module.qualname``) decorated without a cache in this process."""
    return tuple(_uncached)


def njit(*args, **flags):
    """``numba.njit(**flags)``; with ``cache=True``, falls back to ``cache=False`` for a function
    numba cannot cache (see the module docstring). Used as ``@njit(**flags)`` or ``@njit``."""
    if args and callable(args[0]) and len(args) == 1:
        return njit(**flags)(args[0])
    if args:
        raise TypeError("jit_cache.njit takes the function or keyword flags only")

    def decorate(func):
        if not flags.get("cache"):
            return numba.njit(**flags)(func)
        try:
            return numba.njit(**flags)(func)
        except RuntimeError as exc:
            if "no locator available" not in str(exc):    # numba's only sign of it (numba.core.caching)
                raise
            if not _uncached:       # (line 0 of the kernel's file: one line, without a source line)
                warnings.warn_explicit(f"numba cannot cache compiled kernels here (no writable NUMBA_CACHE_DIR, "
                                       f"source __pycache__ or user cache folder for {func.__module__}); they "
                                       "compile at each run's first call", CacheUnavailableWarning,
                                       func.__code__.co_filename, 0, module=func.__module__)
            _uncached.append(f"{func.__module__}.{func.__qualname__}")
            return numba.njit(**{**flags, "cache": False})(func)
    return decorate
