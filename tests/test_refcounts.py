"""No reference counting in the fused loop's sample loop (avc/engine/passes.py's docstring: the trap).

numba removes the atomic incref/decref pairs of an inlined helper's array arguments, except where a
helper reads an array only in a branch or has a loop in each of two branches: there the pair stays at
every call, silently (the reference noise read under ``if has_m1`` kept one pair a narrowband sample
and cost 4 %; the tones' rotation written as one helper kept six and cost 1.4x). This test counts the
calls of NRT_incref with gdb over a run of 1000 and one of 3000 samples on the 75-mode rotor: the
difference, 2000 samples' worth, must stay below 0.5 a sample (none; the count of the set-up is the
same for both runs). Skipped where gdb is missing or cannot trace (no ptrace).
"""
import os
import re
import shutil
import subprocess
import sys
import textwrap

import pytest

PROBE = textwrap.dedent("""
    import os, signal, sys
    from benchmarks.bench_closedloop import _inputs
    from avc.engine.kernel import loop_kernel
    from numba.core.runtime import nrt
    form, concepts, addr_file = sys.argv[1], tuple(sys.argv[2].split("+")), sys.argv[3]
    runs = {n: _inputs(concepts, n, form)[:4] for n in (1000, 3000)}
    for args in runs.values():
        loop_kernel(*args)                      # compiled (or loaded) before the count starts
    with open(addr_file, "w") as fh:
        fh.write(hex(nrt.rtsys.library.get_pointer_to_function("NRT_incref")))
    os.kill(os.getpid(), signal.SIGTRAP)        # gdb sets its breakpoint here
    for n in (1000, 3000):
        loop_kernel(*runs[n])
        os.kill(os.getpid(), signal.SIGTRAP)    # gdb reads the hit count here
""")

GDB_COMMANDS = textwrap.dedent("""
    set pagination off
    handle SIGTRAP stop nopass
    run
    python
    gdb.execute('break *' + open(r'{addr}').read().split()[0])
    end
    ignore 1 100000000
    continue
    info breakpoints
    continue
    info breakpoints
    continue
""")


def _increfs(tmp_path, form, concepts):
    """(count after the 1000-sample run, count after the 3000-sample run) of NRT_incref calls."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    probe, cmds, addr = tmp_path / "probe.py", tmp_path / "cmds.gdb", tmp_path / "addr.txt"
    probe.write_text(PROBE)
    cmds.write_text(GDB_COMMANDS.format(addr=addr))
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(["gdb", "-q", "-batch", "-x", str(cmds), "--args", sys.executable, str(probe), form,
                        concepts, str(addr)], capture_output=True, text=True, env=env, timeout=1800, cwd=root)
    hits = [int(h) for h in re.findall(r"breakpoint already hit (\d+) time", r.stdout)]
    if len(hits) != 2:
        pytest.skip(f"gdb could not trace the probe (rc {r.returncode}): {(r.stdout + r.stderr)[-300:]}")
    return hits


@pytest.mark.skipif(shutil.which("gdb") is None, reason="gdb is not installed")
@pytest.mark.parametrize("form,concepts", [("narrowband", "c3"), ("fir", "c3"), ("narrowband", "c3+c4")])
def test_no_reference_counting_per_sample(tmp_path, form, concepts):
    first, both = _increfs(tmp_path, form, concepts)
    per_sample = (both - 2 * first) / 2000.0   # (3000-sample run) - (1000-sample run), both past the set-up
    assert per_sample < 0.5, f"{per_sample:.2f} NRT_incref calls a sample in the fused loop ({form}, {concepts})"
