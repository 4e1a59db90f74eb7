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

Every grid and [fixed] value is checked against its key's range before anything runs (scenario
keys: avc.schema; plain keys: avc.studies.cases.check_case_value); inf is allowed where the key
allows it (e.g. snr_err_db = inf: no noise) and written "inf" in ids, the journal and JSON files.

SIGINT (Ctrl-C) and SIGTERM stop a sweep at once (the local workers are terminated, not waited
for; the CLI exits 130 or 143); the workers also die with their parent, even by kill -9 (Linux
PR_SET_PDEATHSIG plus a thread that watches os.getppid()). The CLI exits 1 when any case failed.

Workers run with one BLAS thread each (local processes are spawned with
``OPENBLAS_NUM_THREADS=1`` etc., which is what Dask's nanny does for its workers): a multithreaded
BLAS sums in a different order, so without this the rows would depend on the executor.

Modules: :mod:`~avc.sweep.spec` (spec TOML, grid, ids), :mod:`~avc.sweep.journal` (resumable
journal), :mod:`~avc.sweep.executors` (local processes, Dask), :mod:`~avc.sweep.results` (rows,
CSV/Parquet), :mod:`~avc.sweep.run` (:func:`run_sweep`).
"""
from __future__ import annotations

from avc.sweep.executors import (SINGLE_THREAD_ENV, dask_client, default_workers, local_pool, pool_pids,
                                 run_one, single_thread_blas_env, start_pool, terminate_pool,
                                 worker_blas_threads)
from avc.sweep.journal import JOURNAL, SPEC_COPY, Journal, read_journal
from avc.sweep.results import SweepResult, make_rows, rows_to_csv, rows_to_parquet, write_results
from avc.sweep.run import SweepInterrupted, run_sweep
from avc.sweep.spec import (ID_DIGITS, SPEC_TABLES, SWEEP_KEYS, SweepSpec, canonical_json, case_id,
                            encode_inf, load_spec)

__all__ = ["ID_DIGITS", "JOURNAL", "SINGLE_THREAD_ENV", "SPEC_COPY", "SPEC_TABLES", "SWEEP_KEYS",
           "Journal", "SweepInterrupted", "SweepResult", "SweepSpec", "canonical_json", "case_id",
           "dask_client", "default_workers", "encode_inf", "load_spec", "local_pool", "make_rows",
           "pool_pids", "read_journal", "rows_to_csv", "rows_to_parquet", "run_one", "run_sweep",
           "single_thread_blas_env", "start_pool", "terminate_pool", "worker_blas_threads",
           "write_results"]
