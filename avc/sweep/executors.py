"""Where the cases of a sweep run: :func:`run_one` (one case, never raises) shipped to a pool of
spawned local processes (one BLAS thread each) or to a Dask cluster; each yields (case id, record)
as cases finish."""
from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

from avc.errors import AvcError, InputError
from avc.io import to_jsonable

# What dask's nanny sets for its workers (distributed.nanny.pre-spawn-environ); the local pool does the same.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


# ---------------------------------------------------------------------------------------- one case

def run_one(case: dict, scenario_path=None) -> dict:
    """Run one case and never raise: ``{"status": "ok", "metrics": {...}}`` or
    ``{"status": "failed", "error": "...", "error_type": "...", ...}``; plus ``elapsed_s``.

    This is the function the executors ship to the workers (module-level, so it pickles by name).
    """
    t0 = time.perf_counter()
    try:
        from avc.studies.cases import run_case
        from avc.threads import blas_threads

        with blas_threads():                                 # one BLAS thread (AVC_BLAS_THREADS), Dask too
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


# --------------------------------------------------------------------------------------- executors

@contextmanager
def single_thread_blas_env():
    """Set SINGLE_THREAD_ENV in os.environ while worker processes are spawned, then restore it
    (with ``AVC_BLAS_THREADS=n`` set, n threads instead of one)."""
    from avc.threads import default_threads

    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    n = default_threads()
    os.environ.update({k: str(n) for k in SINGLE_THREAD_ENV})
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
    """A ProcessPoolExecutor of ``workers`` spawned processes with one BLAS thread each, that end
    when this process dies (even by kill -9: see :func:`_worker_init`) and ignore SIGINT (a Ctrl-C
    reaches the whole process group; the parent decides and stops them, :func:`terminate_pool`).

    Processes start on the first submits, so submit inside :func:`single_thread_blas_env` (as
    :func:`run_sweep` does) or call :func:`start_pool` on it. Create and use it from one thread
    that outlives it (Linux's parent-death signal follows the thread that started a worker).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    quiet_resource_tracker()
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))


def quiet_resource_tracker() -> None:
    """Start multiprocessing's resource tracker (if it does not run yet) without this process's stderr.

    The tracker is a process of its own that outlives its parent by a moment and, on CPython 3.11, can
    find a pool's semaphore that the parent has unlinked but not yet unregistered when the parent stops
    at once (a sweep stopped by a signal: its workers terminated): it then warns of "1 leaked semaphore"
    and of the missing file on the stderr it was given (CPython gh-114062), after the one line a stopped
    sweep prints. Its stderr is /dev/null (it still unlinks what is left): fd 2 points there for the
    moment the tracker is started (a child keeps fds 0-2 whatever it is passed)."""
    from multiprocessing import resource_tracker

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (AttributeError, OSError, ValueError):           # no stderr to keep: nothing to hide it from
        resource_tracker.ensure_running()
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        resource_tracker.ensure_running()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


_PR_SET_PDEATHSIG = 1


def _worker_init(parent_pid: int) -> None:
    """In each local worker: ignore SIGINT; die with the parent (prctl PR_SET_PDEATHSIG = SIGKILL on
    Linux, and a watchdog thread polling os.getppid() every 0.2 s anywhere); BLAS thread limit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):                    # pragma: no cover - no prctl
            pass
    if os.getppid() != parent_pid:                           # the parent died before prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="avc-watch-parent", daemon=True).start()
    from threadpoolctl import threadpool_limits

    from avc.threads import default_threads

    threadpool_limits(limits=default_threads())              # libraries loaded so far; env covers later ones


def _watch_parent(parent_pid: int, period_s: float = 0.2) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(period_s)


def worker_blas_threads() -> dict:
    """In a worker: its pid and the largest thread count of its loaded BLAS/OpenMP pools (a test hook)."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return {"pid": os.getpid(), "ppid": os.getppid(),
            "max_threads": max((p["num_threads"] for p in threadpool_info()), default=1)}


def pool_pids(pool) -> list:
    """Pids of the worker processes a ProcessPoolExecutor has started (empty for other executors)."""
    return sorted(getattr(pool, "_processes", None) or {})


def terminate_pool(pool, timeout_s: float = 2.0) -> None:
    """Stop a local pool now: SIGTERM every worker (SIGKILL after ``timeout_s``), without waiting for
    running cases; the pending futures end as BrokenProcessPool. (Cancelling them first makes the
    pool's manager thread fail on them: CPython 3.11 InvalidStateError.)"""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + timeout_s
    for p in procs:
        p.join(max(deadline - time.monotonic(), 0.0))
        if p.is_alive():                                     # pragma: no cover - ignored SIGTERM
            p.kill()
            p.join(1.0)
    pool.shutdown(wait=False)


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

    futures, finished = {}, False
    try:
        with single_thread_blas_env():
            for cid, case in jobs:
                futures[pool.submit(run_one, case, scenario_path)] = cid
        for fut in as_completed(futures):
            try:
                rec = fut.result()
            except BrokenProcessPool as exc:
                raise InputError(f"a worker process died ({exc}); the finished cases are in the journal, "
                                 "run the sweep again with resume") from None
            yield futures[fut], rec
        finished = True
    finally:
        if owned and finished:
            pool.shutdown(wait=True, cancel_futures=True)
        elif owned:                                          # interrupted or failed: do not wait for cases
            terminate_pool(pool)                             # (its futures end as BrokenProcessPool)
        else:
            for fut in futures:
                fut.cancel()


DASK_SCHEMES = ("tcp", "tls", "ws", "wss")
DASK_TIMEOUT_ENV = "AVC_DASK_CONNECT_TIMEOUT_S"


def check_dask_address(address, timeout_s: float) -> None:
    """``address`` must be SCHEME://HOST:PORT (scheme one of DASK_SCHEMES) or HOST:PORT, and a TCP
    connection to it must open within ``timeout_s``; InputError naming dask_address otherwise."""
    import socket
    from urllib.parse import urlsplit

    text = str(address).strip()
    form = f"expected {'|'.join(DASK_SCHEMES)}://HOST:PORT or HOST:PORT, e.g. tcp://10.0.0.5:8786"
    u = urlsplit(text if "://" in text else "tcp://" + text)
    try:
        host, port = u.hostname, u.port
    except ValueError:
        host, port = None, None
    if u.scheme not in DASK_SCHEMES or not host or port is None or u.path not in ("", "/") or u.query:
        raise InputError(f"dask_address: {text!r}: not a scheduler address; {form}", parameter="dask_address")
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        why = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise InputError(f"dask_address: {text}: cannot connect to the scheduler at {host}:{port} within "
                         f"{timeout_s:g} s ({why}; {DASK_TIMEOUT_ENV} sets the wait)",
                         parameter="dask_address") from None


def dask_client(address):
    """``dask.distributed.Client(address)`` (not made the default client); InputError if dask is not
    installed, the address is malformed or the scheduler cannot be reached within
    AVC_DASK_CONNECT_TIMEOUT_S seconds (default 5)."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError("dask_address: dask.distributed is not installed; pip install avc[dask]",
                         parameter="dask_address") from None
    text = os.environ.get(DASK_TIMEOUT_ENV, "").strip() or "5"
    try:
        timeout_s = float(text)
    except ValueError:
        timeout_s = float("nan")
    if not (0 < timeout_s < float("inf")):
        raise InputError(f"{DASK_TIMEOUT_ENV} must be a number of seconds > 0, got {text!r}",
                         parameter=DASK_TIMEOUT_ENV)
    check_dask_address(address, timeout_s)
    import gc
    import sys

    hook = sys.unraisablehook
    sys.unraisablehook = lambda _u: None   # a half-made Client's __del__ would print a traceback
    try:
        try:
            return Client(address, set_as_default=False, timeout=timeout_s)
        except Exception as exc:           # anything answering there that is not a Dask scheduler
            why = (str(exc).splitlines() or [""])[0][:160] or type(exc).__name__
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise InputError(f"dask_address: {address}: no Dask scheduler answered there ({why})", parameter="dask_address")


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
