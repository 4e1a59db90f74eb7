"""The ``avc`` command line. Each command family lives in its own module with a
``register(subparsers)`` function; this file only wires them together and turns
user errors into one line on stderr with exit status 2."""
from __future__ import annotations

import argparse
import sys

from avc.cli import absorber, bench, compare, fxlms, plant, sweep
from avc.cli.common import OneLineParser, add_scenario_args  # noqa: F401 - re-exported
from avc.cli.common import describe_os_error, stdout_named
from avc.cli.validate import check_args, out_locked
from avc.errors import AvcError

# Modules that contribute sub-commands, in the order they appear in --help.
COMMAND_MODULES = (
    plant,      # modes, concepts, parametric
    fxlms,      # fxlms, noise
    absorber,   # absorber params|slowflow|simulate|rotor
    compare,    # compare
    bench,      # bench
    sweep,      # sweep
)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="avc", description=(
        "Active vibration control of a single-stage geared rotor: FE plant, actuator concepts, "
        "FxLMS loop, internal-resonance absorber. SI units inside; Hz and rpm at the edges."))
    parser.add_argument("--version", action="version", version="avc 0.1.0")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_args(args)
        from avc.threads import blas_threads

        with blas_threads(), stdout_named(), out_locked(args):    # one BLAS thread unless AVC_BLAS_THREADS says so
            rc = args.func(args)
            sys.stdout.flush()        # a full disk under stdout shows here, not at the interpreter's exit
    except AvcError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        sys.stderr.write(f"avc {args.command}: error: {msg}\n")
        return 2
    except FileNotFoundError as exc:
        sys.stderr.write(f"avc {args.command}: error: file not found: {exc.filename}\n")
        return 2
    except BrokenPipeError:          # the reader went away (e.g. `avc concepts --json | head`)
        sys.stdout = None
        return 0
    except OSError as exc:           # an output that cannot be written: disk full, name too long, no permission
        sys.stderr.write(f"avc {args.command}: error: {describe_os_error(exc)}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("avc: interrupted\n")
        return 130
    return int(rc or 0)


def run() -> None:
    """The ``avc`` command (console script and ``python -m avc``): :func:`main`, then leave at once.
    Every command has closed its files and ended its workers when main returns; the interpreter's
    teardown would still free numba's compiled code one LLVM object at a time (0.4 s of a 6 s
    compare), so the process runs its atexit handlers, flushes its output and ends with os._exit;
    if a thread or a child process still runs, it exits normally instead (waiting for them).

    Before main, the objects of the modules imported so far (numpy, scipy, numba, avc: ~64 000 tracked
    by the garbage collector) are frozen (gc.freeze) out of its reach: they live as long as the process
    anyway, and each full collection walked them all (in an avc compare, measured with gc callbacks:
    3 full passes took 0.19 s, 2 take 0.06 s now; the collector's total went from 0.31 to 0.19 s)."""
    import atexit
    import gc
    import os
    import threading

    gc.freeze()
    rc = main()
    mp = sys.modules.get("multiprocessing")
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon]
    if others or (mp is not None and mp.active_children()):
        sys.exit(rc)          # something still runs: the normal exit, which waits for it
    atexit._run_exitfuncs()   # (multiprocessing's clean-up of its semaphores among them: 0.00 s)
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (BrokenPipeError, ValueError, OSError):
            pass
    os._exit(rc)


if __name__ == "__main__":  # pragma: no cover
    run()
