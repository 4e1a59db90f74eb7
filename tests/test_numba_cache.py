"""numba's on-disk cache (``cache=True``) checks only the stamp of the file that defines a kernel, not
of the files whose ``inline="always"`` helpers it compiles in: a change in controllers/steps.py alone
would leave a user's cached kernels running the old steps (shown below on two small modules). So each
kernel module that inlines from other files lists them in SOURCE_DEPENDENCIES with a fingerprint of
their text in DEPENDENCY_DIGEST: a change there fails this test until the digest line is updated,
which changes the kernel's own file and so its cache stamp."""
import ast
import hashlib
import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
KERNEL_MODULES = ("avc.engine.kernel", "controllers._kernels")


def digest(files) -> str:
    """sha256 (first 16 hex digits) over each file's repository path and text (line ends as LF)."""
    h = hashlib.sha256()
    for f in files:
        h.update(f.encode() + b"\0" + (ROOT / f).read_bytes().replace(b"\r\n", b"\n") + b"\0")
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", KERNEL_MODULES)
def test_the_digest_of_the_inlined_files_is_current(name):
    mod = importlib.import_module(name)
    now = digest(mod.SOURCE_DEPENDENCIES)
    assert mod.DEPENDENCY_DIGEST == now, (
        f"{name}: a file it inlines changed; set DEPENDENCY_DIGEST = \"{now}\" in {mod.__file__} "
        f"(numba would otherwise keep serving the kernels compiled from the old text)")


@pytest.mark.parametrize("name", KERNEL_MODULES)
def test_every_project_module_with_numba_code_it_imports_is_listed(name):
    mod = importlib.import_module(name)
    tree = ast.parse(Path(mod.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module
                and n.module.split(".")[0] in ("avc", "controllers", "plant")}
    files = {str(Path(*m.split(".")).with_suffix(".py")) for m in imported}
    jitted = {f for f in files if "njit" in (ROOT / f).read_text() or f.endswith("records.py")}
    assert jitted and jitted <= set(mod.SOURCE_DEPENDENCIES), (jitted, mod.SOURCE_DEPENDENCIES)


def test_numba_cache_does_not_see_a_change_in_an_inlined_helper(tmp_path):
    """The reason for the digests: a cached g that inlines f from another file keeps f's old body
    after f changes (numba 0.59-0.68). Should numba start to notice, this fails, and the digests can go."""
    (tmp_path / "dep.py").write_text(textwrap.dedent("""
        from numba import njit
        @njit(inline="always", cache=True)
        def f(x):
            return x + 1.0
        """))
    (tmp_path / "user.py").write_text(textwrap.dedent("""
        from numba import njit
        from dep import f
        @njit(cache=True)
        def g(x):
            return f(x) * 2.0
        """))
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}

    def run():
        return float(subprocess.run([sys.executable, "-c", "from user import g; print(g(1.0))"], cwd=tmp_path,
                                    env=env, capture_output=True, text=True, check=True, timeout=120).stdout)

    assert run() == 4.0
    (tmp_path / "dep.py").write_text((tmp_path / "dep.py").read_text().replace("x + 1.0", "x + 10.0"))
    assert run() == 4.0          # still (1 + 1) * 2 from the cache, not (1 + 10) * 2
