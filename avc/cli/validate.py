"""Checks of command-line values shared by several commands, run before any computing.

``check_args(args)`` looks at the attributes a sub-command's parser defines (``seed``, ``snr_*_db``,
``out``, ``max_hz``, ``only``, ``snrs_db`` and the numbers of :data:`FLAG_RANGES`) and raises
:class:`avc.errors.InputError` naming the flag and what is allowed. Every numeric flag has a range,
checked before any arithmetic, so no overflow or numpy RuntimeWarning reaches the terminal.
``check_out`` refuses an ``--out`` that is an existing file or a place that cannot be written, so
that a long run does not fail at its end."""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

from avc.errors import InputError
from avc.schema import ABSORBER_SCHEMA, ROTOR_SCHEMA, Key

# Flags that are also keys of a sweep's fxlms case take that case's range (avc.studies.cases); the
# others are given here. A flag of the same name in several commands has the same range everywhere.
CASE_FLAGS = ("mesh_hz", "harmonics", "duration_s", "taps", "mu", "leak", "model_phase_error_deg",
              "snr_ref_db", "snr_err_db", "seed")
MAX_COUNT = 2**31 - 1          # a count beyond this is no run (and would overflow the kernels' int)
FLAG_RANGES = {
    "mesh_hz_end": Key("float", "Hz", 1.0, 5e4),
    "force_limit_n": Key("float", "N or N m", 1e-3, 1e9, allow_inf=True, off=math.inf),
    "voltage_limit": Key("float", "V", 1e-2, 1e4),
    "seeds": Key("int", "-", 1, MAX_COUNT),
    "points": ROTOR_SCHEMA["study"]["points"],
    "f_min_hz": ROTOR_SCHEMA["study"]["f_min_hz"],
    "f_max_hz": ROTOR_SCHEMA["study"]["f_max_hz"],
    "max_hz": Key("float", "Hz", 0.0, 1e7, lower_open=True),
    "sigma_min": Key("float", "-", -10.0, 10.0),
    "sigma_max": Key("float", "-", -10.0, 10.0),
    "sigma_step": Key("float", "-", 1e-6, 10.0),
    "t_end": ABSORBER_SCHEMA["time"]["fig5_t_end_s"],
    "workers": Key("int", "-", 1, 4096),
    "band": Key("float", "Hz", 0.0, 5e4),                  # avc fxlms --reference: the band LO,HI
    "te_random_rms_m": Key("float", "m", 0.0, 1e-3),       # ... the random TE's RMS
}


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def check_number_flags(args) -> None:
    """Each numeric attribute of ``args`` named in CASE_FLAGS or FLAG_RANGES within its range (a list,
    e.g. ``--leak 0,0.1``, entry by entry); text values (comma lists) are parsed and checked by their
    command."""
    from avc.errors import ScenarioError
    from avc.studies.cases import check_case_value

    for dest in CASE_FLAGS + tuple(FLAG_RANGES):
        value = getattr(args, dest, None)
        if value is None or isinstance(value, str):
            continue
        for v in (value if isinstance(value, list) else [value]):
            try:
                if dest in FLAG_RANGES:
                    FLAG_RANGES[dest].check(dest, v)
                else:
                    check_case_value("fxlms", dest, v)
            except (InputError, ScenarioError) as exc:      # "dest: ...": main names the flag
                raise InputError(str(exc), parameter=dest) from None


# the longest sibling of the folder avc writes: atomic_dir's ".NAME.old.xxxxxxxx" (out_lock's
# ".NAME.lock" is shorter)
_STAGE_EXTRA = len(".") + len(".old.") + 8


def check_out(path, flag: str = "--out") -> None:
    """``path`` must be a folder (new or existing) whose parent can be written. A path the system
    refuses (a name over the file system's limit, no permission, a read-only place) is an InputError
    naming the path and the system's reason."""
    if str(path).strip() == "":
        raise InputError(f"{flag}: give a folder path, got an empty string")
    try:
        _check_out(path, flag)
    except OSError as exc:
        raise InputError(f"{flag} {path}: {exc.strerror or exc}", parameter="out") from None


def _check_out(path, flag: str) -> None:
    p = Path(os.path.realpath(os.path.expanduser(str(path))))
    if p.exists() and not p.is_dir():
        raise InputError(f"{flag} {path}: exists and is a file, not a folder; give a new or existing folder")
    a = p.parent
    while not a.exists():
        a = a.parent
    if not a.is_dir():
        raise InputError(f"{flag} {path}: {a} is a file, not a folder, so the folder cannot be made")
    name_max = os.pathconf(a, "PC_NAME_MAX")
    n = len(os.fsencode(p.name))
    if n + _STAGE_EXTRA > name_max:
        raise InputError(f"{flag} {path}: the folder name is {n} bytes long; at most {name_max - _STAGE_EXTRA} "
                         f"here (the file system allows {name_max}; the atomic write adds a prefix)",
                         parameter="out")
    for where in ([a, p] if p.exists() else [a]):
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".avc-probe.", dir=where))
        except OSError as exc:
            raise InputError(f"{flag} {path}: cannot write in {where} ({exc.strerror or exc})",
                             parameter="out") from None


def check_args(args) -> None:
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise InputError(f"--seed must be a whole number >= 0, got {seed}")
    check_number_flags(args)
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
    dask = getattr(args, "dask", None)
    if dask is not None and not str(dask).strip():
        raise InputError("--dask: give the scheduler's address, e.g. tcp://10.0.0.5:8786, got an empty string "
                         "(leave --dask out to run on local worker processes)", parameter="dask_address")
    out = getattr(args, "out", None)
    if out is not None:
        check_out(out)


def parse_snrs_db(text) -> list:
    """'0,10,20' -> [0.0, 10.0, 20.0]; at least one SNR, each in [-60, 300] dB (the sweep's range of
    snr_*_db; inf, no noise, is no point of an SNR sweep)."""
    from avc.cli.common import parse_number_list

    return parse_number_list(text, "--snrs-db", "SNRs in dB", lambda v: -60.0 <= v <= 300.0,
                             "every SNR must be a number of dB in [-60, 300]",
                             f"give at least one SNR in dB, got {str(text)!r}")


def out_locked(args):
    """The lock on ``args.out`` (avc.io.out_lock) for the command's whole run, so that a second run on
    the same folder refuses at its start instead of replacing the first one's files at its end; a
    no-op context without ``--out``."""
    import contextlib

    from avc.io import out_lock

    out = getattr(args, "out", None)
    return out_lock(os.path.expanduser(str(out))) if out else contextlib.nullcontext()
