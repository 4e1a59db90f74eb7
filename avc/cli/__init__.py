"""The ``avc`` command line. Each command family lives in its own module with a
``register(subparsers)`` function; this file only wires them together and turns
user errors into one line on stderr with exit status 2."""
from __future__ import annotations

import argparse
import sys

from avc import __version__
from avc.cli import absorber, bench, compare, controllers, fxlms, paths, plant, sweep
from avc.cli.common import OneLineParser, add_scenario_args  # noqa: F401 - re-exported
from avc.cli.common import describe_os_error, silence_stdout, stdout_named
from avc.cli.validate import check_args, out_locked
from avc.errors import AvcError
from controllers.errors import ControllerError
from plant.errors import PlantError

# Modules that contribute sub-commands, in the order they appear in --help.
COMMAND_MODULES = (
    plant,      # modes, concepts, parametric
    fxlms,      # fxlms, noise
    paths,      # paths
    absorber,   # absorber params|slowflow|simulate|rotor
    compare,    # compare
    controllers,  # controllers
    bench,      # bench
    sweep,      # sweep
)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="avc", description=(
        "Active vibration control of a single-stage geared rotor: FE plant, actuator concepts, "
        "FxLMS loop, internal-resonance absorber. SI units inside; Hz and rpm at the edges."))
    parser.add_argument("--version", action="version", version=f"avc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


# The library names its parameters; a flag is "--" + the parameter with "-" for "_" wherever the
# parameter is also the flag's dest in the command's namespace. These are the exceptions.
FLAG_OF_PARAMETER = {
    "path": "--scenario",
    "overrides": "--set",
    "voltage_limit_v": "--voltage-limit",
    "check_stability": "--no-stability-check",
    "t_end_s": "--t-end",
    "target": "--target-mode",
    "out_dir": "--out",
    "dask_address": "--dask",
    "model_response": "--model-file",
    "fxlms_duration_s": "--duration-s",
}


def flag_of(parameter, args) -> str | None:
    """The command-line flag of a library parameter in this command, or None (a scenario key, or a
    parameter the command does not expose)."""
    if not parameter:
        return None
    if parameter == "concepts" and args.command == "concepts":
        return "--combine" if getattr(args, "combine", None) else "--concepts"
    flag = FLAG_OF_PARAMETER.get(parameter) or "--" + parameter.replace("_", "-")
    dest = "overrides" if flag == "--set" else flag[2:].replace("-", "_")
    return flag if dest.isidentifier() and hasattr(args, dest) else None


def flag_message(exc, args) -> str:
    """The first line of the error's message as ``--flag: ...``, its parameter turned into this command's flag."""
    msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
    param = getattr(exc, "parameter", None)
    flag = flag_of(param, args)
    if flag is None:
        return msg
    for sep in (": ", " "):          # "taps: expected ..." and "taps must be ..." alike
        if msg.startswith(param + sep):
            return f"{flag}: {msg[len(param) + len(sep):]}"
    return f"{flag}: {msg}"


def main(argv=None) -> int:
    """Run the ``avc`` command line on ``argv`` (default ``sys.argv[1:]``) and return its exit status:
    0 done, 1 a check failed (``avc bench``), 2 bad input (one line on stderr), 130 interrupted.
    The console script and ``python -m avc`` pass the status to ``sys.exit``; nothing here ends the
    process or changes its settings, so a caller's ``finally`` and a profiler's report run as usual."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:        # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else 0 if exc.code is None else 2
    try:
        check_args(args)
        from avc.threads import blas_threads

        with blas_threads(), stdout_named(), out_locked(args):    # one BLAS thread unless AVC_BLAS_THREADS says so
            rc = args.func(args)
            sys.stdout.flush()        # a full disk under stdout shows here, not at the interpreter's exit
    except (AvcError, PlantError, ControllerError) as exc:     # bad input, by class: exit status 2
        sys.stderr.write(f"avc {args.command}: error: {flag_message(exc, args)}\n")
        return 2
    except FileNotFoundError as exc:
        sys.stderr.write(f"avc {args.command}: error: file not found: {exc.filename}\n")
        return 2
    except BrokenPipeError:          # the reader went away (e.g. `avc concepts --json | head`)
        silence_stdout()
        return 0
    except OSError as exc:           # an output that cannot be written: disk full, name too long, no permission
        sys.stderr.write(f"avc {args.command}: error: {describe_os_error(exc)}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("avc: interrupted\n")
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
