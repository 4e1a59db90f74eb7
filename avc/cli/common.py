"""What every ``avc`` sub-command shares: the one-line argparse and the scenario flags."""
from __future__ import annotations

import argparse
import os
import sys
from contextlib import contextmanager

from avc.errors import InputError, WorkLimitError


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as a single line and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def add_scenario_args(parser: argparse.ArgumentParser) -> None:
    """``--scenario FILE`` and repeatable ``--set KEY=VALUE`` (precedence: --set > file > built-in)."""
    parser.add_argument("--scenario", metavar="FILE", default=None,
                        help="scenario TOML file (default: the built-in baseline, avc/scenarios/baseline.toml, "
                             "described in docs/rotor.rst)")
    parser.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                        help="override one scenario value, e.g. --set rotor.bearing_k_n_per_m=4e7 "
                             "(repeatable; `avc modes --list-keys` lists the keys)")


def parse_number_list(text, name: str, plural: str, ok, must_be: str, at_least_one: str) -> list:
    """A comma-separated list of numbers: each must pass ``ok``; empty entries are skipped; messages
    name ``name`` ("{name}: {must_be}, got X", "{name}: {at_least_one}")."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise InputError(f"{name}: {part!r} is not a number; expected comma-separated {plural}") from None
        if not ok(v):
            raise InputError(f"{name}: {must_be}, got {part}")
        out.append(v)
    if not out:
        raise InputError(f"{name}: {at_least_one}")
    return out


def parse_hz_list(text: str, name: str = "--mesh-hz") -> list:
    """'150,300' -> [150.0, 300.0]; every entry a frequency in [1, 5e4] Hz (a sweep's mesh_hz range)."""
    return parse_number_list(text, name, "frequencies in Hz", lambda v: 1.0 <= v <= 5e4,
                             "every frequency must be in [1, 50000] Hz", "give at least one frequency in Hz")


def add_allow_large_arg(parser: argparse.ArgumentParser) -> None:
    """``--allow-large``: run work estimated above the limits of :mod:`avc.worklimits`."""
    from avc.worklimits import LIMIT_BYTES, LIMIT_S, format_bytes, format_seconds

    parser.add_argument("--allow-large", action="store_true", dest="allow_large",
                        help=f"run even when the work is estimated above {format_seconds(LIMIT_S)} or "
                             f"{format_bytes(LIMIT_BYTES)} (default: refuse it, with the estimate)")


@contextmanager
def work_limit_in_flags(flags: dict):
    """A WorkLimitError of the library restated with the command line's flags (``flags``: API
    parameter -> flag) and ``--allow-large`` instead of ``allow_large=True``."""
    try:
        yield
    except WorkLimitError as exc:
        est = getattr(exc, "estimate", None)
        if est is None:
            raise
        raise WorkLimitError(est.message(flags, allow="--allow-large"), parameter="--allow-large") from None


STDOUT = "standard output"


class _NamedStdout:
    """Standard output whose failed writes raise an OSError naming it (``> /dev/full``), so the
    one-line message can say which output failed; everything else is the stream's own."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, STDOUT) from exc

    def flush(self):
        try:
            return self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, STDOUT) from exc

    def __getattr__(self, name):
        return getattr(self._stream, name)


class stdout_named:
    """``with stdout_named():`` a write error on standard output names it (see :class:`_NamedStdout`);
    sys.stdout is restored on leaving."""

    def __enter__(self):
        self._saved = sys.stdout
        if sys.stdout is not None:
            sys.stdout = _NamedStdout(sys.stdout)
        return self

    def __exit__(self, *exc):
        sys.stdout = self._saved
        return False


def silence_stdout() -> None:
    """Point the stdout file descriptor at /dev/null (a reader gone away, a full disk), so that the
    interpreter's last flush of what is still buffered does not fail on it again (the recipe of
    Python's signal docs)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (AttributeError, OSError, ValueError):   # (stdout replaced by an object without a descriptor)
        pass


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError that ended a command: the path (or standard output) and the system's
    reason. Text standard output could not take is dropped, so that the interpreter's exit does not
    fail on it a second time."""
    reason = exc.strerror or str(exc)
    if exc.filename == STDOUT:
        silence_stdout()
        return f"cannot write to {STDOUT}: {reason}"
    return reason if exc.filename is None else f"{exc.filename}: {reason}"
