"""The rotor through the one engine gives the numbers of the old closed-loop kernel (issue 9).

The golden files in tests/golden/ were written by the kernel that came before avc/engine (removed in
fb327fb), after the physics corrections of issue 8 (regenerate with ``python tests/golden/make_golden.py``). Every number
of each JSON must agree to REL = 1e-7 relative, every string exactly. On the CPU where the goldens were
taken the two kernels agreed to 1.2e-13 (they round differently in the last bit: the actuator's ZOH gain
is g1 b_act f instead of g1 (b_act f)) and the test held 1e-11. On another CPU (an AMD EPYC, OpenBLAS
picking its Haswell kernels) LAPACK's eigen-solution of the rotor rounds differently: the lowest modes
carry a round-off of eps lambda_max / lambda ~ 1e-8 relative, measured 3.5e-11 in the absorber's tuning
frequency and 5e-11 in c4's force at 300 Hz, and the loop amplifies it where a line is cancelled deep
(2.2e-8 in the attenuation of compare's c4 row at the tuning point, 1.7e-8 in the 0.1 dB attenuation of
the c1_torque run with reference noise). 1e-7 is 5x the largest seen and still far below any change of
the physics or of the loop (those move figures by 1e-4 and more);
the predicted noise floors in dB to 1e-5 dB (see FLOOR_DB_ABS). Before the goldens were taken the old
kernel's line_noise_power was given the eigen closed form of avc/engine/noise.py: its Lyapunov solve had
been 1.3 dB off on the stiff c1_torque loop at 150 Hz (a doubling-algorithm covariance and the direct sum
agree with the closed form to 1e-7; tests/test_engine.py).
The voltage-limited run is left out: at the clamp boundary a last-bit difference flips one clamp
decision and the saturated trajectory then drifts (measured 1e-8 after 1310 samples).
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
from make_golden import CASES, run  # noqa: E402

GOLDEN = Path(__file__).parent / "golden"
REL = 1e-7      # the cross-CPU LAPACK round-off, amplified (see the docstring)
# the predicted noise floors (residual_floor_db, above_floor_db, line_floor_db) come from an eigen-
# decomposition of the loop matrix whose eigenvectors have a condition number ~1e9, so the last-bit
# differences of mu and the weights reach them amplified to ~1e-7 relative (measured 1.4e-7 dB)
FLOOR_DB_ABS = 1e-5
# the absorber study is not the engine's (it has its own integrator: its rows and verdict are left out, and
# its settling time was halved after the goldens, 0.002 dB); the convergence rule is the text that
# documents the rule (now worded for any plant: "base periods", "several error sensors")
SKIP_KEYS = {"absorber", "convergence_rule"}


def _walk(a, b, path, out):
    if isinstance(a, dict) and a.get("concept") == "absorber":
        return   # an absorber row of compare: the absorber study (its own RK4 integrator), not the engine
    if isinstance(a, str) and isinstance(b, str) and path.startswith("compare.verdicts") and "absorber" in a:
        return   # the verdict quoting the absorber study's numbers
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) <= set(b), f"{path}: keys {sorted(set(a) - set(b))} missing"
        for k in a:
            if k not in SKIP_KEYS:
                _walk(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            _walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, bool) or a is None or isinstance(a, str):
        if a != b:
            out.append(f"{path}: {a!r} != {b!r}")
    elif isinstance(a, (int, float)):
        floor = "floor_db" in path.split(".")[-1].split("[")[0]
        tol = dict(rel_tol=REL, abs_tol=FLOOR_DB_ABS if floor else 1e-300)
        if not isinstance(b, (int, float)) or not math.isclose(a, b, **tol):
            out.append(f"{path}: {a!r} != {b!r}")
    else:
        raise AssertionError(f"{path}: unexpected type {type(a)}")


@pytest.mark.parametrize("name", sorted(CASES))
def test_engine_reproduces_the_old_kernel(name, tmp_path):
    gold = json.loads((GOLDEN / f"{name}.json").read_text())
    new = run(CASES[name], tmp_path / "out")
    diffs = []
    _walk(gold["result"], new, name, diffs)
    assert not diffs, "\n".join(diffs[:20])
