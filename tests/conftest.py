import contextlib
import io
import os
import subprocess
import sys
import traceback

import pytest

from avc.scenario import load_scenario

os.environ.setdefault("MPLBACKEND", "Agg")

@pytest.fixture(scope="session")
def baseline():
    return load_scenario()


def run_cli_subprocess(*args, timeout=3600):
    """Run ``python -m avc ARGS`` as a subprocess; returns CompletedProcess (text). The timeout only
    guards against a hang (an hour): on a loaded machine a run may take many times its quiet time."""
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return subprocess.run([sys.executable, "-m", "avc", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def run_cli(*args, timeout=3600):
    """``avc ARGS``, as the command line runs it: :func:`avc.cli.main` in this process (the interpreter
    start and the imports of a subprocess cost about 1.2 s a call), its stdout and stderr captured and
    its exit status returned as a CompletedProcess. An exception that escapes main is what a user
    would see as a traceback: exit status 1 with the traceback on stderr. (The sweep's signal handlers
    are put back when it returns, as run_sweep's own tests check.) What needs a real process (a
    signal, a pty, ``python -m``, the exit itself) uses :func:`run_cli_subprocess` or its own.
    (``timeout`` is the subprocess form's; a run in this process has none.)"""
    args = [str(a) for a in args]
    from avc.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(args)
        except SystemExit as exc:            # argparse: --help (0) and usage errors (2)
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except Exception:                    # noqa: BLE001 - a traceback, as the user would get it
            traceback.print_exc()
            rc = 1
    return subprocess.CompletedProcess(["avc", *args], rc, out.getvalue(), err.getvalue())


@pytest.fixture
def cli():
    return run_cli
