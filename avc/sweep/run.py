""":func:`run_sweep`: every case of a spec not yet in the journal, on the chosen executor, then the
results files."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from concurrent.futures import Executor
from pathlib import Path

from avc import checks
from avc.errors import InputError, InputTypeError
from avc.sweep.executors import _iter_dask, _iter_local, dask_client, default_workers, local_pool
from avc.sweep.journal import JOURNAL, SPEC_COPY, Journal, _prepare_out, read_journal
from avc.sweep.results import SweepResult, make_rows, write_results
from avc.sweep.spec import SweepSpec, case_id, encode_inf, load_spec

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by SIGINT (Ctrl-C) or SIGTERM: the workers are stopped, every finished case is
    in the journal (``--resume`` runs the rest). ``signum``; ``n_done`` of ``n_cases`` in ``journal``."""

    def __init__(self, signum=signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.n_done, self.n_cases, self.journal = None, None, None


def _raise_interrupted(signum, frame):
    for s in STOP_SIGNALS:                                   # a second signal does not break the clean-up
        signal.signal(s, signal.SIG_IGN)
    raise SweepInterrupted(signum)


@contextmanager
def _stop_on_signals():
    """SIGINT and SIGTERM raise :class:`SweepInterrupted` in the main thread (elsewhere: unchanged)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {s: signal.signal(s, _raise_interrupted) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


def _case_mean(spec: SweepSpec, key: str, default):
    """The mean of ``key`` over the cases: its grid values' mean (each value is in the same number of
    cases), its fixed value, else ``default``."""
    if key in spec.grid:
        vals = [v for v in spec.grid[key] if isinstance(v, (int, float)) and not isinstance(v, bool)]
        return sum(vals) / len(vals) if vals else default
    v = spec.fixed.get(key, default)
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) else default


def sweep_work(spec: SweepSpec, workers: int):
    """The estimated time and memory of ``spec``'s cases on ``workers`` processes (:mod:`avc.worklimits`),
    from the grid's sizes alone: no case is made."""
    from avc import worklimits

    if spec.kind == "fxlms":
        from avc.scenario import load_scenario

        fs = _case_mean(spec, "time.fs_hz", None) or load_scenario(spec.scenario).time.fs_hz
        n = _case_mean(spec, "duration_s", 2.0) * fs
        harm, taps = _case_mean(spec, "harmonics", 1), _case_mean(spec, "taps", 32)
        fir = spec.fixed.get("form") == "fir" or "fir" in spec.grid.get("form", ())
        per_case = worklimits.closed_loop(n, worklimits.ROTOR_BLOCKS, 3, taps if fir else 2 * harm, 1,
                                          n_lines=harm).seconds
    elif spec.kind == "absorber":
        per_case = worklimits.SWEEP_S_ABSORBER_CASE
    else:
        per_case = worklimits.SWEEP_S_FREQUENCY_CASE
    sizes = " x ".join(str(len(v)) for v in spec.grid.values())
    return worklimits.sweep_cases(spec.n_cases, per_case, workers, inputs=(("grid", f"{sizes} values"),))


def run_sweep(spec_path_or_dict, out_dir, executor="local", workers=None, dask_address=None,
              resume=False, progress=True, allow_large: bool = False) -> SweepResult:
    """Run every case of a spec that is not yet in ``out_dir``'s journal; write the results.

    executor: "local" (a pool of ``workers`` spawned processes, default all cores), "dask"
    (``dask.distributed.Client(dask_address)``), or a ready ``concurrent.futures.Executor``
    (used as is, not shut down; see :func:`local_pool`). Rows are the same for any of them.
    progress: a tqdm bar on stderr (cases done, failed, time left).

    SIGINT (Ctrl-C) and SIGTERM, when run in the main thread, stop the sweep at once: local workers
    are terminated without waiting for their running cases, Dask futures cancelled, and
    :class:`SweepInterrupted` (a KeyboardInterrupt) is raised; the journal holds every finished case.

    allow_large: run even when the grid's cases are estimated above :mod:`avc.worklimits`' limits
    (refused otherwise, with the estimate, before any case is made).
    """
    t0 = time.perf_counter()
    if not isinstance(spec_path_or_dict, (SweepSpec, dict, str, os.PathLike)):
        raise InputTypeError(f"spec_path_or_dict: expected a spec file path, a dict or a SweepSpec, got "
                             f"{type(spec_path_or_dict).__name__}", parameter="spec_path_or_dict")
    if not isinstance(out_dir, (str, os.PathLike)):
        raise InputTypeError(f"out_dir: expected a folder path, got {type(out_dir).__name__}", parameter="out_dir")
    workers = checks.optional(checks.count, workers, "workers", 1)
    if not isinstance(executor, Executor):
        checks.choice(executor, "executor", ("local", "dask"))
    if dask_address is not None and not isinstance(dask_address, str):
        raise InputTypeError(f"dask_address: expected a str such as tcp://10.0.0.5:8786, got "
                             f"{type(dask_address).__name__}", parameter="dask_address")
    resume = checks.flag(resume, "resume")
    progress = checks.flag(progress, "progress")
    spec = spec_path_or_dict if isinstance(spec_path_or_dict, SweepSpec) else load_spec(spec_path_or_dict)
    if executor == "dask" and not dask_address:
        raise InputError("dask_address: give the scheduler address, e.g. tcp://10.0.0.5:8786", parameter="dask_address")
    if executor == "dask" and workers is not None:
        raise InputError("workers: applies to the local executor; a Dask cluster has its own workers",
                         parameter="workers")
    from avc import worklimits

    worklimits.check(sweep_work(spec, workers or (default_workers() if executor == "local" else 1)), allow_large)
    cases = spec.cases()
    ids = [case_id(c) for c in cases]
    if len(set(ids)) != len(ids):                            # pragma: no cover - sha256 collision
        raise InputError("spec: two cases have the same id", parameter="spec")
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
        with _stop_on_signals(), Journal(out / JOURNAL, valid_len) as journal:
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
                        line = {"id": cid, "case": encode_inf(case_of[cid]), **rec}
                        journal.append(line)
                        records[cid] = line
                        if rec["status"] != "ok":
                            n_failed += 1
                            bar.set_postfix(failed=n_failed)
                        bar.update(1)
                finally:
                    it.close()                               # cancel what is left, stop an owned pool
    except KeyboardInterrupt as exc:
        stop = exc if isinstance(exc, SweepInterrupted) else SweepInterrupted(signal.SIGINT)
        try:                                                 # what the journal holds (a signal may land
            n_done = len(read_journal(out / JOURNAL)[0])     # between its write and `records`)
        except InputError:                                   # pragma: no cover
            n_done = len(records)
        stop.n_done, stop.n_cases, stop.journal = n_done, len(jobs_all), str(out / JOURNAL)
        raise stop from None
    finally:
        bar.close()
        if client is not None:                               # dask, but nothing was left to run
            client.close()
    rows = make_rows(jobs_all, records)
    files = write_results(out, rows)
    return SweepResult(rows=rows, n_done=len(records), n_failed=n_failed, wall_s=time.perf_counter() - t0,
                       n_cases=len(jobs_all), n_resumed=n_resumed, out_dir=str(out),
                       files=[str(out / SPEC_COPY), str(out / JOURNAL), *files], spec=spec)
