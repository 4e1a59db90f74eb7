"""Checks of command-line values shared by several commands, run before any computing.

``check_args(args)`` looks at the attributes a sub-command's parser defines (``seed``, ``snr_*_db``,
``out``, ``max_hz``, ``only``, ``snrs_db``) and raises :class:`avc.errors.InputError` naming the flag
and what is allowed. ``check_out`` refuses an ``--out`` that is an existing file or a place that
cannot be written, so that a long run does not fail at its end."""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

from avc.errors import InputError


def check_out(path, flag: str = "--out") -> None:
    """``path`` must be a folder (new or existing) whose parent can be written."""
    p = Path(os.path.realpath(os.path.expanduser(str(path))))
    if str(path).strip() == "":
        raise InputError(f"{flag}: give a folder path, got an empty string")
    if p.exists() and not p.is_dir():
        raise InputError(f"{flag} {path}: exists and is a file, not a folder; give a new or existing folder")
    a = p.parent
    while not a.exists():
        a = a.parent
    if not a.is_dir():
        raise InputError(f"{flag} {path}: {a} is a file, not a folder, so the folder cannot be made")
    for where in ([a, p] if p.exists() else [a]):
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".avc-probe.", dir=where))
        except OSError as exc:
            raise InputError(f"{flag} {path}: cannot write in {where} ({exc.strerror or exc})") from None


def check_args(args) -> None:
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise InputError(f"--seed must be a whole number >= 0, got {seed}")
    for name in ("snr_err_db", "snr_ref_db"):
        v = getattr(args, name, None)
        if v is not None and (math.isnan(v) or v == -math.inf):
            flag = "--" + name.replace("_", "-")
            raise InputError(f"{flag} must be a number of dB or inf (no noise), got {v}")
    max_hz = getattr(args, "max_hz", None)
    if max_hz is not None and not (math.isfinite(max_hz) and max_hz > 0):
        raise InputError(f"--max-hz must be a finite frequency > 0 Hz, got {max_hz}")
    only = getattr(args, "only", None)
    if only is not None and not [n for n in only.split(",") if n.strip()]:
        raise InputError(f"--only: give at least one benchmark name, got {only!r}")
    snrs = getattr(args, "snrs_db", None)
    if snrs is not None:
        parse_snrs_db(snrs)
    out = getattr(args, "out", None)
    if out is not None:
        check_out(out)


def parse_snrs_db(text) -> list:
    """'0,10,20' -> [0.0, 10.0, 20.0]; at least one finite SNR in dB."""
    from avc.cli.common import parse_number_list

    return parse_number_list(text, "--snrs-db", "SNRs in dB", math.isfinite, "every SNR must be a finite number of dB",
                             f"give at least one SNR in dB, got {str(text)!r}")
