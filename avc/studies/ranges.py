"""The ranges of a run's numbers (mesh frequency, duration, step size, leakage, SNRs, seed, counts),
shared by the run itself (:func:`avc.studies.fxlms.fxlms_case`), a sweep's cases
(:mod:`avc.studies.cases`) and the command line's flags; each checked before any arithmetic on it.
"""
from __future__ import annotations

import math

from avc.errors import InputError

# a mesh line below 1 Hz needs a run of a second or more per period: no gear transmission's
MIN_MESH_HZ = 1.0
# a step a millionth of the bound adapts in no run of plausible length (1e-300 gave attenuation 0)
MIN_MU_FRACTION = 1e-6
# mu and leak (their units depend on the concept) are capped far above any stable value, so that
# mu x leak cannot overflow
MAX_STEP = 1e30


def finite_range(lo=-math.inf, hi=math.inf, lo_open=False, inf_ok=False, whole=False):
    """A checker: a number in lo..hi (lo excluded if lo_open); +inf too if inf_ok; whole numbers if whole."""
    def check(key, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (whole and not isinstance(v, int)):
            raise InputError(f"{key}: expected {'a whole number' if whole else 'a number'}, got {v!r}", parameter=key)
        if not whole and isinstance(v, int) and abs(v) > 2**53:
            # (beyond float's exact integers, and beyond the int64 of the results table)
            raise InputError(f"{key}: the integer {v} is too large to keep exactly; give a number in the "
                             f"range as a float, e.g. {_float_text(v)}", parameter=key)
        if inf_ok and v == math.inf:
            return v
        if not math.isfinite(v) or (v <= lo if lo_open else v < lo) or v > hi:
            lb = "(" if lo_open else "["
            lo_t, hi_t = (str(lo), str(hi)) if whole else (f"{lo:g}", f"{hi:g}")
            allowed = f"{lb}{lo_t}, {hi_t}]" + (" or inf" if inf_ok else "")
            raise InputError(f"{key}: {v!r} is out of range; allowed {allowed}", parameter=key)
        return v
    return check


def _float_text(v: int) -> str:
    try:
        return f"{float(v):g}"
    except OverflowError:
        return "1e+30"


RUN_NUMBERS = {
    "mesh_hz": finite_range(MIN_MESH_HZ, 5e4),
    "harmonics": finite_range(1, 64, whole=True),
    "duration_s": finite_range(0.0, 3600.0, lo_open=True),
    "taps": finite_range(1, 4096, whole=True),
    "mu": finite_range(0.0, MAX_STEP, lo_open=True),
    "mu_fraction": finite_range(MIN_MU_FRACTION, 1.0 - 1e-12),
    "leak": finite_range(0.0, MAX_STEP),
    "model_phase_error_deg": finite_range(-180.0, 180.0),
    "snr_ref_db": finite_range(-60.0, 300.0, inf_ok=True),
    "snr_err_db": finite_range(-60.0, 300.0, inf_ok=True),
    "seed": finite_range(0, 2**32 - 1, whole=True),
}
