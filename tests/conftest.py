import contextlib
import io
import os
import subprocess
import sys
import traceback

import pytest

from avc.scenario import load_scenario

os.environ.setdefault("MPLBACKEND", "Agg")

# Commands that always run in a child process: the sweep installs signal handlers and starts worker
# processes, bench starts its own subprocesses; every other command runs in this process (below).
SUBPROCESS_COMMANDS = {"sweep", "bench"}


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
    would see as a traceback: exit status 1 with the traceback on stderr. The sweep and bench, and
    whatever needs a real process (signals, pty, ``python -m``), run as a subprocess
    (:func:`run_cli_subprocess`)."""
    args = [str(a) for a in args]
    if args and args[0] in SUBPROCESS_COMMANDS:
        return run_cli_subprocess(*args, timeout=timeout)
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
