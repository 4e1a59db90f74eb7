"""The outcome of a sweep: :class:`SweepResult`, one flat row per case in grid order, and the
results files (``results.csv``, ``results.parquet``, or ``results.json`` without pyarrow)."""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

from avc.io import atomic_write_bytes, atomic_write_json, atomic_write_text, to_jsonable
from avc.sweep.spec import SweepSpec, encode_inf


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`. ``rows`` are in grid order; wall_s is this run's wall time [s]."""

    rows: list
    n_done: int                     # cases with a record (ran now or earlier, failed ones included)
    n_failed: int
    wall_s: float
    n_cases: int = 0
    n_resumed: int = 0              # cases taken from the journal instead of being run
    out_dir: str = ""
    files: list = field(default_factory=list)
    spec: SweepSpec | None = None


def make_rows(cases_with_ids, records) -> list:
    """One flat row per case in grid order: id, status, case keys, metrics, error. Case values are kept
    as given (an inf stays a float inf: "inf" in the CSV, inf in Parquet, "inf" in JSON files); a
    non-finite metric is None."""
    rows = []
    for cid, case in cases_with_ids:
        rec = records[cid]
        row = {"id": cid, "status": rec["status"], **case}
        for k, v in (rec.get("metrics") or {}).items():
            if k not in row:
                row[k] = v
        row["error"] = rec.get("error")
        rows.append({k: v if k in case else to_jsonable(v) for k, v in row.items()})   # a case's inf stays
    cols = _columns(rows)                                    # every row has every column (None = no value)
    return [{c: r.get(c) for c in cols} for r in rows]


def _columns(rows) -> list:
    cols = {}
    for r in rows:
        for k in r:
            cols.setdefault(k, None)
    if "error" in cols:                                      # error last
        del cols["error"]
        cols["error"] = None
    return list(cols)


def rows_to_csv(rows) -> str:
    cols = _columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else
                    (json.dumps(encode_inf(r[c])) if isinstance(r[c], list) else r[c]) for c in cols])
    return buf.getvalue()


def rows_to_parquet(rows) -> bytes | None:
    """Parquet bytes of the rows, or None if pyarrow is not installed. A column pyarrow cannot
    type (e.g. strings and numbers mixed) is stored as JSON text."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    cols = _columns(rows)
    arrays = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        try:
            arrays[c] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):
            arrays[c] = pa.array([None if v is None else json.dumps(encode_inf(v)) for v in vals], pa.string())
    buf = io.BytesIO()
    pq.write_table(pa.table(arrays), buf)
    return buf.getvalue()


def write_results(out_dir, rows) -> list:
    out = Path(out_dir)
    files = [out / "results.csv"]
    atomic_write_text(files[0], rows_to_csv(rows))
    pq_bytes = rows_to_parquet(rows)
    if pq_bytes is not None:
        files.append(out / "results.parquet")
        atomic_write_bytes(files[-1], pq_bytes)
    else:
        files.append(out / "results.json")
        atomic_write_json(files[-1], encode_inf(rows))
    return [str(f) for f in files]
