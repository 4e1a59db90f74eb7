"""One progress bar per long command, on stderr (tqdm), and none when stderr is not a terminal or
with ``--quiet``. The studies take a plain ``progress`` callback and never import this module or tqdm:
a :class:`Progress` is such a callback (``bar()``, ``bar(n)``, ``bar(label=...)``, ``bar(0, total=N)``)."""
from __future__ import annotations

import sys


def add_quiet_arg(parser) -> None:
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bar on stderr (there is none anyway when stderr is not a terminal)")


def bar_enabled(quiet: bool = False, stream=None) -> bool:
    """True when a bar should be drawn: not --quiet and ``stream`` (default stderr) is a terminal."""
    if quiet:
        return False
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):          # closed or not a file
        return False


class Progress:
    """A single tqdm bar on ``stream`` (default stderr), redrawn in place and cleared at the end; a
    no-op when :func:`bar_enabled` says no. Use as a context manager; call it to advance."""

    def __init__(self, desc: str, total=None, unit: str = "it", quiet: bool = False, stream=None,
                 unit_scale: bool = False, min_interval_s: float = 0.1):
        self._bar = None
        stream = sys.stderr if stream is None else stream
        if bar_enabled(quiet, stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, unit_scale=unit_scale, file=stream,
                             leave=False, dynamic_ncols=True, disable=False,
                             mininterval=min_interval_s)

    @property
    def active(self) -> bool:
        return self._bar is not None

    def __call__(self, n=1, label=None, total=None) -> None:
        b = self._bar
        if b is None:
            return
        if not isinstance(n, (int, float)) or isinstance(n, bool):   # a study passing only a label
            n, label = 1, n if label is None else label
        if total is not None:
            b.total = total
        if label is not None:
            b.set_postfix_str(str(label), refresh=False)
        if n:
            b.update(n)
        elif total is not None:
            b.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
