"""The memory budget: sizes are estimated before anything large is allocated.

The budget is ``AVC_MEMORY_BUDGET_MB`` megabytes (2**20 bytes) of the environment, default 4096.
:func:`check_memory` refuses an estimate above it with an :class:`avc.errors.InputError` that names
the flag(s) setting the size and the estimate."""
from __future__ import annotations

import math
import os

from avc.errors import InputError

ENV = "AVC_MEMORY_BUDGET_MB"
DEFAULT_MB = 4096.0


def memory_budget_mb() -> float:
    text = os.environ.get(ENV, "").strip()
    if not text:
        return DEFAULT_MB
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{ENV} must be a number of megabytes > 0, got {text!r}")
    return v


def check_memory(estimate_bytes: float, what: str, parameter: str | None = None) -> None:
    """Raise InputError if ``estimate_bytes`` exceeds the budget; ``what`` names the parameters and sizes
    (starting with ``parameter``, the one the error is reported on)."""
    budget = memory_budget_mb()
    mb = float(estimate_bytes) / 2**20
    if not mb <= budget:
        raise InputError(f"{what} needs about {mb:.4g} MB, above the memory budget of {budget:g} MB "
                         f"(set {ENV} to change it)", parameter=parameter)
