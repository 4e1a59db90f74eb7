"""The resumable journal of a sweep: ``OUT/cases.jsonl`` (append-only, one fsync'ed line per finished
case) and ``OUT/sweep.json`` (the normalised spec and its digest, which --resume checks)."""
from __future__ import annotations

import json
import os
from pathlib import Path

from avc.errors import InputError
from avc.io import atomic_write_json
from avc.sweep.spec import SweepSpec

JOURNAL = "cases.jsonl"
SPEC_COPY = "sweep.json"


def read_journal(path, valid_ids=None):
    """Records of a journal by id, and the byte length of its complete lines.

    A final line without its newline, or that does not parse, is a torn write and is ignored;
    a bad line anywhere else is an error. Duplicate ids keep the first record.
    """
    path = Path(path)
    if not path.exists():
        return {}, 0
    data = path.read_bytes()
    records, pos, lineno = {}, 0, 0
    while pos < len(data):
        end = data.find(b"\n", pos)
        lineno += 1
        if end < 0:                                          # torn final line
            break
        try:
            rec = json.loads(data[pos:end])
            if not isinstance(rec, dict) or "id" not in rec or "case" not in rec:
                raise ValueError("not a case record")
        except ValueError:
            if end + 1 >= len(data):                         # last line: torn
                break
            raise InputError(f"resume: {path} line {lineno} is corrupt; give another folder",
                             parameter="resume") from None
        if valid_ids is not None and rec["id"] not in valid_ids:
            raise InputError(f"resume: {path} line {lineno} has case {rec['id']} that is not in this spec; "
                             "give another folder", parameter="resume")
        records.setdefault(rec["id"], rec)
        pos = end + 1
    return records, pos


class Journal:
    """Append-only JSON-lines file; each record is one os.write of one full line, then fsync."""

    def __init__(self, path, valid_len: int | None = None):
        self.path = Path(path)
        self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        if valid_len is not None and os.fstat(self.fd).st_size > valid_len:
            os.ftruncate(self.fd, valid_len)                 # drop a torn final line before appending
            os.fsync(self.fd)

    def append(self, rec: dict) -> None:
        line = (json.dumps(rec, allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")
        n = os.write(self.fd, line)
        while n < len(line):                                 # short write (disk full, signal): finish it
            n += os.write(self.fd, line[n:])
        os.fsync(self.fd)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _prepare_out(out: Path, spec: SweepSpec, digest: str, resume: bool):
    if out.exists() and not out.is_dir():
        raise InputError(f"out_dir: {out}: exists and is not a folder", parameter="out_dir")
    nonempty = out.is_dir() and any(out.iterdir())
    if nonempty and not resume:
        raise InputError(f"out_dir: {out}: folder exists and is not empty; resume the sweep or give another folder",
                         parameter="out_dir")
    copy = out / SPEC_COPY
    if resume and copy.exists():
        try:
            old = json.loads(copy.read_text())["digest"]
        except (ValueError, KeyError, TypeError):
            raise InputError(f"resume: {copy} is not a sweep record; give another folder", parameter="resume") from None
        if old != digest:
            raise InputError(f"resume: {out} holds a sweep of a different spec or scenario file "
                             f"(digest {old[:12]} != {digest[:12]}); give another folder", parameter="resume")
    elif resume and (out / JOURNAL).exists():
        raise InputError(f"resume: {out} has a journal but no {SPEC_COPY}; give another folder", parameter="resume")
    else:
        atomic_write_json(copy, {**spec.to_dict(), "digest": digest, "n_cases": spec.n_cases})
