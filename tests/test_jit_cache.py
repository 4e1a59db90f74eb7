"""A home folder that cannot be written (numba finds no cache folder, "no locator available"): the
kernels compile without a cache, decided per function at import, with one warning (issue 21)."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import json, warnings, numpy as np
warnings.simplefilter("default")
import controllers.fxlms as f, jit_cache, numba
rng = np.random.default_rng(3)
x = rng.standard_normal(400); d = rng.standard_normal(400)
s = np.array([0.0, 0.6, 0.3]); shat = s.copy()
e, u, w = f.run_fir_fxlms(x, d, s, shat, taps=4, mu=0.01)
print(json.dumps({"file": f.__file__, "uncached": list(jit_cache.uncached()), "e": e.tolist(),
                  "numba_cache_dir": numba.config.CACHE_DIR}))
"""


def _unwritable_tree(tmp_path) -> Path:
    """A copy of the packages whose every __pycache__ is a file: numba's in-tree locator cannot use it
    (as root no folder is read-only, so the folder is made impossible instead)."""
    src = tmp_path / "src"
    for pkg in ("controllers", "jit_cache"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    for d in [src, *[p for p in src.rglob("*") if p.is_dir()]]:
        (d / "__pycache__").write_text("not a folder")
    return src


def test_no_writable_cache_folder_compiles_without_a_cache_and_warns_once(tmp_path):
    from controllers.fxlms import run_fir_fxlms

    src = _unwritable_tree(tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_CACHE_HOME", "PYTHONPATH")}
    env.update(HOME="/proc/avc-no-home", NUMBA_CACHE_DIR="/proc/avc-no-cache", PYTHONPATH=str(src),
               PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, cwd=tmp_path,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout)
    assert out["file"].startswith(str(src)), out["file"]           # the copy ran, not the checkout
    assert out["numba_cache_dir"] == "/proc/avc-no-cache"          # numba's own setting left as it was
    warn = [ln for ln in r.stderr.splitlines() if "CacheUnavailableWarning" in ln]
    assert len(warn) == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "compile at each run's first call" in warn[0]
    assert "controllers._kernels.fxlms_fir_batch" in out["uncached"]
    # the uncached kernel computes what the cached one does (same flags, same machine)
    rng = np.random.default_rng(3)
    x, d = rng.standard_normal(400), rng.standard_normal(400)
    s = np.array([0.0, 0.6, 0.3])
    e, _, _ = run_fir_fxlms(x, d, s, s.copy(), taps=4, mu=0.01)
    np.testing.assert_allclose(out["e"], e, rtol=1e-12, atol=1e-15)
    assert abs(e[-100:]).mean() < abs(d[-100:]).mean()             # and it adapted: not a zero record


def test_a_writable_place_keeps_the_cache(tmp_path):
    """With somewhere to write (NUMBA_CACHE_DIR here) nothing is uncached and nothing warns."""
    src = _unwritable_tree(tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "nbcache"), PYTHONPATH=str(src), PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, cwd=tmp_path,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout)["uncached"] == [] and "Warning" not in r.stderr
    assert any((tmp_path / "nbcache").rglob("*.nbi"))

