"""Sweeps: many cases from one TOML spec, on local processes or a Dask cluster, resumable.

A spec file::

    [sweep]
    name = "example"              # names the default output folder sweep-<name>/
    kind = "frequency"            # passed to avc.studies.cases.run_case (default "frequency")
    scenario = "my.toml"          # optional, relative to the spec file
    [grid]                        # case key -> list of values; the grid is their Cartesian product
    concept = ["c3", "c4"]
    mesh_hz = [200.0, 300.0]      # Hz
    "rotor.shaft_radius_m" = [4.76e-3, 6.35e-3]   # m; any scenario key section.name
    [fixed]                       # single values added to every case
    variant = "single"

Grid order: the keys in the order they are written, the last one varying fastest. Every case has
a stable id, the first 12 hex digits of the SHA-256 of its canonical JSON (sorted keys).

Output folder ``OUT``:

* ``sweep.json``   the normalised spec and its digest (written first; --resume checks it)
* ``cases.jsonl``  append-only journal, one line per finished case, in completion order; every
  line is one ``os.write`` followed by ``fsync``, so a kill leaves at most one torn final line,
  which resume drops
* ``results.csv`` and ``results.parquet`` (``results.json`` without pyarrow): one row per case in
  grid order, written atomically once every case has finished

The unit of work is :func:`avc.studies.cases.run_case`; a case that raises, or that returns
``diverged: true``, is recorded as ``status = "failed"`` with its reason and the sweep goes on.

Workers run with one BLAS thread each (local processes are spawned with
``OPENBLAS_NUM_THREADS=1`` etc., which is what Dask's nanny does for its workers): a multithreaded
BLAS sums in a different order, so without this the rows would depend on the executor.
"""
from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import re
import sys
import time
import tomllib
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from avc.errors import AvcError, InputError
from avc.io import atomic_write_bytes, atomic_write_json, atomic_write_text, to_jsonable

SPEC_TABLES = ("sweep", "grid", "fixed")
SWEEP_KEYS = ("name", "kind", "scenario")
JOURNAL = "cases.jsonl"
SPEC_COPY = "sweep.json"
ID_DIGITS = 12
# What dask's nanny sets for its workers (distributed.nanny.pre-spawn-environ); the local pool does the same.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)?$")


# --------------------------------------------------------------------------------------------- spec

def canonical_json(obj) -> str:
    """The JSON text that ids and digests are computed from (sorted keys, no spaces)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def case_id(case: dict) -> str:
    """Stable id of a case: first 12 hex digits of the SHA-256 of its canonical JSON."""
    return hashlib.sha256(canonical_json(case).encode("utf-8")).hexdigest()[:ID_DIGITS]


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec. ``grid`` maps each key to a tuple of values (in file order)."""

    name: str
    kind: str
    scenario: str | None            # absolute path of the scenario file, or None (built-in baseline)
    grid: dict
    fixed: dict = field(default_factory=dict)

    @property
    def n_cases(self) -> int:
        return math.prod(len(v) for v in self.grid.values())

    def cases(self) -> list:
        """Every case of the grid, in grid order (last grid key varies fastest)."""
        keys = list(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            case = {"kind": self.kind, **dict(zip(keys, values)), **self.fixed}
            out.append(case)
        return out

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "scenario": self.scenario,
                "grid": {k: list(v) for k, v in self.grid.items()}, "fixed": dict(self.fixed)}

    def digest(self) -> str:
        """SHA-256 of the normalised spec plus the scenario file's bytes: a resume must match it."""
        h = hashlib.sha256(canonical_json(self.to_dict()).encode("utf-8"))
        if self.scenario is not None:
            h.update(Path(self.scenario).read_bytes())
        return h.hexdigest()


def _check_value(where: str, v):
    """A case value is a string, bool, finite-or-infinite number, or a flat list of those."""
    if isinstance(v, (str, bool, int)):
        return v
    if isinstance(v, float):
        if math.isnan(v):
            raise InputError(f"{where}: nan is not allowed")
        return v
    if isinstance(v, list) and all(isinstance(x, (str, bool, int, float)) and not
                                   (isinstance(x, float) and math.isnan(x)) for x in v):
        return list(v)
    raise InputError(f"{where}: expected a string, number, bool or flat list of those, got {v!r}")


def _known_case_keys(kind: str):
    """Per-kind plain (non-dotted) case keys if avc.studies.cases publishes them (``CASE_KEYS``), else None."""
    import avc.studies.cases as cases

    table = getattr(cases, "CASE_KEYS", None)
    if isinstance(table, dict) and kind in table:
        return set(table[kind]) | {"kind"}
    return None


def _check_key(table: str, key, kind: str, scenario_keys: set, plain_keys):
    if not isinstance(key, str) or not _KEY_RE.match(key):
        raise InputError(f"[{table}] {key!r}: a case key is a name or section.name")
    if key == "kind":
        raise InputError(f"[{table}] kind: set the case kind once, as [sweep] kind")
    if "." in key:
        if key not in scenario_keys:
            raise InputError(f"[{table}] {key!r}: unknown scenario key; `avc modes --list-keys` lists them")
    elif plain_keys is not None and key not in plain_keys:
        raise InputError(f"[{table}] {key!r}: not a key of the {kind!r} kind; allowed: "
                         f"{', '.join(sorted(plain_keys - {'kind'}))} or a scenario key section.name")


def load_spec(spec, base_dir=None) -> SweepSpec:
    """Validate a spec (a TOML path or a dict already parsed) into a :class:`SweepSpec`.

    A relative ``scenario`` path is taken relative to the spec file (to ``base_dir``, default the
    current folder, for a dict). Every problem is an :class:`InputError` naming the key.
    """
    from avc.studies.cases import CASE_KINDS
    from avc.scenario import all_keys, load_scenario

    if isinstance(spec, (str, os.PathLike)):
        path = Path(spec)
        if not path.is_file():
            raise InputError(f"spec: file not found: {path}")
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"spec {path}: not valid TOML ({exc})") from None
        base = path.resolve().parent
    elif isinstance(spec, dict):
        data = spec
        base = Path(base_dir or os.getcwd()).resolve()
    else:
        raise InputError(f"spec: expected a TOML path or a dict, got {type(spec).__name__}")

    for table in data:
        if table not in SPEC_TABLES:
            raise InputError(f"spec: unknown table [{table}]; allowed: {', '.join(SPEC_TABLES)}")
        if not isinstance(data[table], dict):
            raise InputError(f"spec: [{table}] must be a table")
    sw = data.get("sweep")
    if sw is None:
        raise InputError("spec: missing [sweep] table (with at least name = \"...\")")
    for k in sw:
        if k not in SWEEP_KEYS:
            raise InputError(f"[sweep] {k!r}: unknown key; allowed: {', '.join(SWEEP_KEYS)}")
    name = sw.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise InputError(f"[sweep] name: expected a name of letters, digits, '_', '.', '-', got {name!r}")
    kind = sw.get("kind", "frequency")
    if kind not in CASE_KINDS:
        raise InputError(f"[sweep] kind: unknown case kind {kind!r}; allowed: {', '.join(CASE_KINDS)}")
    scenario = sw.get("scenario")
    if scenario is not None:
        if not isinstance(scenario, str) or not scenario:
            raise InputError(f"[sweep] scenario: expected a file path, got {scenario!r}")
        p = Path(scenario)
        p = p if p.is_absolute() else base / p
        if not p.is_file():
            raise InputError(f"[sweep] scenario: file not found: {p}")
        load_scenario(p)                       # a bad scenario file fails here, before any case runs
        scenario = str(p.resolve())

    grid_in = data.get("grid")
    if not grid_in:
        raise InputError("spec: missing or empty [grid] table (case key -> list of values)")
    scenario_keys = set(all_keys())
    plain_keys = _known_case_keys(kind)
    grid = {}
    for key, values in grid_in.items():
        _check_key("grid", key, kind, scenario_keys, plain_keys)
        if not isinstance(values, list):
            raise InputError(f"[grid] {key}: expected a list of values, got {values!r}")
        if not values:
            raise InputError(f"[grid] {key}: empty list; give at least one value")
        vals = tuple(_check_value(f"[grid] {key}", v) for v in values)
        seen = set()
        for v in vals:
            c = canonical_json(v)
            if c in seen:
                raise InputError(f"[grid] {key}: value {v!r} is listed twice")
            seen.add(c)
        grid[key] = vals
    fixed = {}
    for key, v in (data.get("fixed") or {}).items():
        _check_key("fixed", key, kind, scenario_keys, plain_keys)
        if key in grid:
            raise InputError(f"[fixed] {key}: also in [grid]; a key is either fixed or swept")
        fixed[key] = _check_value(f"[fixed] {key}", v)
    return SweepSpec(name=name, kind=kind, scenario=scenario, grid=grid, fixed=fixed)


# ---------------------------------------------------------------------------------------- one case

def run_one(case: dict, scenario_path=None) -> dict:
    """Run one case and never raise: ``{"status": "ok", "metrics": {...}}`` or
    ``{"status": "failed", "error": "...", "error_type": "...", ...}``; plus ``elapsed_s``.

    This is the function the executors ship to the workers (module-level, so it pickles by name).
    """
    t0 = time.perf_counter()
    try:
        from avc.studies.cases import run_case

        res = run_case(dict(case), scenario_path=scenario_path)
        metrics = to_jsonable({k: v for k, v in res.items() if k not in case})
        json.dumps(metrics, allow_nan=False)                 # must be plain JSON
        rec = {"status": "ok", "metrics": metrics}
        if res.get("diverged") is True:
            reason = res.get("reason") or res.get("error") or "diverged: true"
            rec = {"status": "failed", "error": str(reason), "error_type": "diverged", "metrics": metrics}
    except AvcError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        rec = {"status": "failed", "error": msg, "error_type": type(exc).__name__}
    except Exception as exc:                                 # recorded, the sweep goes on
        msg = str(exc).splitlines()[0] if str(exc) else ""
        rec = {"status": "failed", "error": f"{type(exc).__name__}: {msg}".rstrip(": "),
               "error_type": type(exc).__name__}
    rec["elapsed_s"] = time.perf_counter() - t0
    return rec


# ----------------------------------------------------------------------------------------- journal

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
            raise InputError(f"--resume: {path} line {lineno} is corrupt; use another --out") from None
        if valid_ids is not None and rec["id"] not in valid_ids:
            raise InputError(f"--resume: {path} line {lineno} has case {rec['id']} that is not in this spec; "
                             "use another --out")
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


# --------------------------------------------------------------------------------------- executors

@contextmanager
def single_thread_blas_env():
    """Set SINGLE_THREAD_ENV in os.environ while worker processes are spawned, then restore it."""
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                                   # pragma: no cover - not Linux
        return os.cpu_count() or 1


def local_pool(workers: int):
    """A ProcessPoolExecutor of ``workers`` spawned processes with one BLAS thread each.

    Processes start on the first submits, so submit inside :func:`single_thread_blas_env` (as
    :func:`run_sweep` does) or call :func:`start_pool` on it.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def start_pool(pool, workers: int) -> float:
    """Start every worker of a :func:`local_pool` (one BLAS thread each) and import avc in it; seconds."""
    t0 = time.perf_counter()
    with single_thread_blas_env():
        futs = [pool.submit(_warm_up) for _ in range(workers)]
    for f in futs:
        f.result()
    return time.perf_counter() - t0


def _warm_up() -> int:
    import avc.studies.cases  # noqa: F401 - import numpy, scipy, plant in the worker

    return os.getpid()


def _iter_local(pool, jobs, scenario_path, owned: bool):
    """Yield (case id, record) as cases finish on a concurrent.futures executor."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    with single_thread_blas_env():
        futures = {pool.submit(run_one, case, scenario_path): cid for cid, case in jobs}
    try:
        for fut in as_completed(futures):
            try:
                rec = fut.result()
            except BrokenProcessPool as exc:
                raise InputError(f"a worker process died ({exc}); the finished cases are in the journal, "
                                 "run again with --resume") from None
            yield futures[fut], rec
    finally:
        for fut in futures:
            fut.cancel()
        if owned:
            pool.shutdown(wait=True, cancel_futures=True)


def dask_client(address):
    """``dask.distributed.Client(address)`` (not made the default client); InputError if dask is not
    installed or the scheduler cannot be reached (timeout: distributed.comm.timeouts.connect)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("--dask: dask.distributed is not installed; pip install avc[dask]") from None
    try:
        return Client(address, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--dask {address}: cannot connect to the scheduler ({exc})") from None


def _iter_dask(client, jobs, scenario_path, digest):
    """Yield (case id, record) as cases finish on a Dask cluster; closes the client at the end."""
    from dask.distributed import as_completed

    try:
        keys = [f"avc-sweep-{digest[:10]}-{cid}" for cid, _ in jobs]
        futs = client.map(run_one, [case for _, case in jobs], scenario_path=scenario_path,
                          key=keys, retries=0)
        by_key = {f.key: cid for f, (cid, _) in zip(futs, jobs)}
        try:
            for fut in as_completed(futs, loop=client.loop):      # no default client needed
                cid = by_key[fut.key]
                try:
                    rec = fut.result()
                except Exception as exc:                     # e.g. KilledWorker: this case kills workers
                    rec = {"status": "failed", "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
                           "error_type": type(exc).__name__, "elapsed_s": None}
                fut.release()
                yield cid, rec
        finally:
            client.cancel(futs)
    finally:
        client.close()


# ------------------------------------------------------------------------------------------ result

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
    """One flat row per case in grid order: id, status, case keys, metrics, error."""
    rows = []
    for cid, case in cases_with_ids:
        rec = records[cid]
        row = {"id": cid, "status": rec["status"], **case}
        for k, v in (rec.get("metrics") or {}).items():
            if k not in row:
                row[k] = v
        row["error"] = rec.get("error")
        rows.append(to_jsonable(row))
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
                    (json.dumps(r[c]) if isinstance(r[c], list) else r[c]) for c in cols])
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
            arrays[c] = pa.array([None if v is None else json.dumps(v) for v in vals], pa.string())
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
        atomic_write_json(files[-1], rows)
    return [str(f) for f in files]


# ------------------------------------------------------------------------------------------- sweep

def _prepare_out(out: Path, spec: SweepSpec, digest: str, resume: bool):
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    nonempty = out.is_dir() and any(out.iterdir())
    if nonempty and not resume:
        raise InputError(f"--out {out}: folder exists and is not empty; use --resume or another --out")
    copy = out / SPEC_COPY
    if resume and copy.exists():
        try:
            old = json.loads(copy.read_text())["digest"]
        except (ValueError, KeyError, TypeError):
            raise InputError(f"--resume: {copy} is not a sweep record; use another --out") from None
        if old != digest:
            raise InputError(f"--resume: {out} holds a sweep of a different spec or scenario file "
                             f"(digest {old[:12]} != {digest[:12]}); use another --out")
    elif resume and (out / JOURNAL).exists():
        raise InputError(f"--resume: {out} has a journal but no {SPEC_COPY}; use another --out")
    else:
        atomic_write_json(copy, {**spec.to_dict(), "digest": digest, "n_cases": spec.n_cases})


def run_sweep(spec_path_or_dict, out_dir, executor="local", workers=None, dask_address=None,
              resume=False, progress=True) -> SweepResult:
    """Run every case of a spec that is not yet in ``out_dir``'s journal; write the results.

    executor: "local" (a pool of ``workers`` spawned processes, default all cores), "dask"
    (``dask.distributed.Client(dask_address)``), or a ready ``concurrent.futures.Executor``
    (used as is, not shut down; see :func:`local_pool`). Rows are the same for any of them.
    progress: a tqdm bar on stderr (cases done, failed, time left).
    """
    t0 = time.perf_counter()
    spec = spec_path_or_dict if isinstance(spec_path_or_dict, SweepSpec) else load_spec(spec_path_or_dict)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"--workers: expected a whole number >= 1, got {workers!r}")
    if isinstance(executor, str) and executor not in ("local", "dask"):
        raise InputError(f"executor: unknown executor {executor!r}; allowed: local, dask")
    if executor == "dask" and not dask_address:
        raise InputError("--dask: give the scheduler address, e.g. tcp://10.0.0.5:8786")
    if executor == "dask" and workers is not None:
        raise InputError("--workers: applies to the local executor; a Dask cluster has its own workers")

    cases = spec.cases()
    ids = [case_id(c) for c in cases]
    if len(set(ids)) != len(ids):                            # pragma: no cover - sha256 collision
        raise InputError("spec: two cases have the same id")
    jobs_all = list(zip(ids, cases))
    digest = spec.digest()
    out = Path(out_dir)
    client = dask_client(dask_address) if executor == "dask" else None   # fail before OUT is touched
    try:
        _prepare_out(out, spec, digest, resume)
        records, valid_len = read_journal(out / JOURNAL, set(ids)) if resume else ({}, 0)
    except BaseException:
        if client is not None:
            client.close()
        raise
    n_resumed = len(records)
    pending = [(cid, case) for cid, case in jobs_all if cid not in records]
    n_failed = sum(1 for r in records.values() if r["status"] != "ok")

    from tqdm import tqdm

    bar = tqdm(total=len(jobs_all), initial=n_resumed, desc=f"sweep {spec.name}", unit="case",
               file=sys.stderr, disable=not progress, dynamic_ncols=True, leave=True)
    bar.set_postfix(failed=n_failed)
    try:
        with Journal(out / JOURNAL, valid_len) as journal:
            if pending:
                if isinstance(executor, Executor):
                    it = _iter_local(executor, pending, spec.scenario, owned=False)
                elif executor == "local":
                    n = min(workers or default_workers(), len(pending))
                    it = _iter_local(local_pool(n), pending, spec.scenario, owned=True)
                else:
                    it, client = _iter_dask(client, pending, spec.scenario, digest), None
                case_of = dict(pending)
                try:
                    for cid, rec in it:
                        line = {"id": cid, "case": case_of[cid], **rec}
                        journal.append(line)
                        records[cid] = line
                        if rec["status"] != "ok":
                            n_failed += 1
                            bar.set_postfix(failed=n_failed)
                        bar.update(1)
                finally:
                    it.close()                               # cancel what is left, stop an owned pool
    finally:
        bar.close()
        if client is not None:                               # dask, but nothing was left to run
            client.close()
    rows = make_rows(jobs_all, records)
    files = write_results(out, rows)
    return SweepResult(rows=rows, n_done=len(records), n_failed=n_failed, wall_s=time.perf_counter() - t0,
                       n_cases=len(jobs_all), n_resumed=n_resumed, out_dir=str(out),
                       files=[str(out / SPEC_COPY), str(out / JOURNAL), *files], spec=spec)
