"""The ``avc`` command line. Each command family lives in its own module with a
``register(subparsers)`` function; this file only wires them together and turns
user errors into one line on stderr with exit status 2."""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from avc.errors import AvcError

# Modules that contribute sub-commands, in the order they appear in --help.
COMMAND_MODULES = (
    "avc.cli_plant",      # modes, concepts, parametric
    "avc.cli_fxlms",      # fxlms, noise
    "avc.cli_absorber",   # absorber params|slowflow|simulate|rotor
    "avc.cli_compare",    # compare
    "avc.cli_bench",      # bench
    "avc.cli_sweep",      # sweep
)


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as a single line and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def add_scenario_args(parser: argparse.ArgumentParser) -> None:
    """``--scenario FILE`` and repeatable ``--set KEY=VALUE`` (precedence: --set > file > built-in)."""
    parser.add_argument("--scenario", metavar="FILE", default=None,
                        help="scenario TOML file (default: the built-in baseline of gear_rotor.md)")
    parser.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                        help="override one scenario value, e.g. --set rotor.bearing_k_n_per_m=4e7 "
                             "(repeatable; `avc modes --list-keys` lists the keys)")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="avc", description=(
        "Active vibration control of a single-stage geared rotor: FE plant, actuator concepts, "
        "FxLMS loop, internal-resonance absorber. SI units inside; Hz and rpm at the edges."))
    parser.add_argument("--version", action="version", version="avc 0.1.0")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        if importlib.util.find_spec(name) is None:
            continue
        importlib.import_module(name).register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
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
    except KeyboardInterrupt:
        sys.stderr.write("avc: interrupted\n")
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
