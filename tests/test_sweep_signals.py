"""avc sweep under signals and failures: SIGTERM / SIGINT stop a running sweep (exit 143 / 130) with a
journal that --resume completes to the rows of an uninterrupted sweep; kill -9 of the parent leaves no
worker alive; exit 1 with "N of M cases failed"; grid values refused before any case runs (exit 2);
inf where a key allows it; mu_fraction; one BLAS thread in the workers; result columns in the summary.
Times are measured but only bounded generously (15 s against the 5 s the issue asks for): no test
depends on the machine's speed."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from avc.errors import InputError
from avc.studies.cases import run_case
from avc.sweep import case_id, load_spec, local_pool, read_journal, run_sweep, worker_blas_threads
from conftest import run_cli

# 8 fxlms cases of 20 s simulated time (about half a second of work each): slow enough to interrupt midway
SLOW = """[sweep]
name = "slow"
kind = "fxlms"
[grid]
concept = ["c3", "c4"]
mu_fraction = [0.1, 0.3]
snr_err_db = [40.0, inf]
[fixed]
duration_s = 20.0
seed = 0
"""
N_SLOW = 8
STOP_BOUND_S = 15.0


def _children(pid) -> list:
    """Pids whose parent is ``pid`` (from /proc; Linux)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out


def _alive(pid) -> bool:
    """True while ``pid`` runs (a zombie, dead but not yet reaped, counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _start(spec, out, workers=2):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.Popen([sys.executable, "-m", "avc", "sweep", spec, "--out", str(out), "--workers",
                             str(workers), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True)


def _wait_for_lines(proc, journal, n=1, timeout_s=180):
    deadline = time.monotonic() + timeout_s
    while not (journal.exists() and journal.read_bytes().count(b"\n") >= n):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the sweep wrote no journal lines"
        time.sleep(0.02)
    kids = _children(proc.pid)
    assert len(kids) >= 2, kids                                     # 2 workers (and the resource tracker)
    return kids


def _wait_gone(pids, timeout_s=STOP_BOUND_S):
    deadline = time.monotonic() + timeout_s
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.02)
    return [p for p in pids if _alive(p)]


@pytest.fixture(scope="module")
def slow_spec(tmp_path_factory):
    d = tmp_path_factory.mktemp("slow")
    (d / "slow.toml").write_text(SLOW)
    return str(d / "slow.toml")


@pytest.fixture(scope="module")
def slow_reference(slow_spec, tmp_path_factory):
    return run_sweep(slow_spec, tmp_path_factory.mktemp("ref") / "o", workers=2, progress=False)


@pytest.mark.parametrize("signum, to_group, status", [(signal.SIGTERM, False, 143), (signal.SIGINT, True, 130)])
def test_signal_stops_then_resume_completes(signum, to_group, status, slow_spec, slow_reference, tmp_path):
    """SIGTERM to the sweep (kill PID) or SIGINT to its process group (a terminal's Ctrl-C)."""
    out = tmp_path / "o"
    proc = _start(slow_spec, out)
    try:
        kids = _wait_for_lines(proc, out / "cases.jsonl")
        t0 = time.monotonic()
        (os.killpg if to_group else os.kill)(proc.pid, signum)
        _, err = proc.communicate(timeout=60)
        stop_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == status, err
    assert stop_s < STOP_BOUND_S, stop_s
    assert _wait_gone(kids) == []                                   # the workers are stopped too
    assert "Traceback" not in err and f"stopped by {signal.Signals(signum).name}" in err and "--resume" in err
    assert len(err.strip().splitlines()) == 1, err
    data = (out / "cases.jsonl").read_bytes()
    assert data.endswith(b"\n")                                     # no torn line
    records, _ = read_journal(out / "cases.jsonl", {case_id(c) for c in load_spec(slow_spec).cases()})
    assert 1 <= len(records) < N_SLOW, f"the signal did not land midway ({len(records)} of {N_SLOW})"
    assert f"{len(records)} of {N_SLOW} cases" in err
    assert not (out / "results.csv").exists()
    # inf in the journal is the string "inf"
    assert {r["case"]["snr_err_db"] for r in records.values()} <= {40.0, "inf"}

    r = run_cli("sweep", slow_spec, "--out", str(out), "--resume", "--workers", "2", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["n_cases"] == N_SLOW and doc["n_resumed"] == len(records) and doc["n_failed"] == 0
    ref = json.loads(json.dumps(slow_reference.rows, allow_nan=True).replace("Infinity", '"inf"'))
    assert doc["rows"] == ref                                       # exact, value by value
    assert [x["snr_err_db"] for x in doc["rows"]] == [40.0, "inf"] * 4


def test_the_resource_tracker_does_not_write_to_our_stderr():
    """A sweep's pool starts multiprocessing's resource tracker with /dev/null for stderr: a process that
    ends at once, with the pool's semaphores not yet unregistered (as a sweep stopped by a signal can:
    the "leaked semaphore" warnings of CPython gh-114062 after the one line it prints, seen once in a
    default run of this suite), leaves its stderr with nothing but its own. The semaphores are leaked
    on purpose here (os._exit); the tracker still removes them. (Without the fix: 2 lines warning of 5
    leaked semaphores, and the tracker's fd 2 the pipe.)"""
    code = ("import os, sys; from avc.sweep import local_pool; from multiprocessing import resource_tracker as rt\n"
            "pool = local_pool(1)   # (no worker started: the pool's queues hold the named semaphores)\n"
            "print(os.readlink(f'/proc/{rt._resource_tracker._pid}/fd/2'))\n"
            "sys.stderr.write('the one line\\n'); sys.stderr.flush(); sys.stdout.flush(); os._exit(0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == os.devnull and r.stderr == "the one line\n", r.stderr


def test_kill_9_of_the_parent_leaves_no_worker(slow_spec, tmp_path):
    out = tmp_path / "o"
    proc = _start(slow_spec, out)
    try:
        kids = _wait_for_lines(proc, out / "cases.jsonl")
        os.kill(proc.pid, signal.SIGKILL)                           # the parent only, not its group
        proc.communicate(timeout=60)
        assert proc.returncode == -signal.SIGKILL
        assert _wait_gone(kids) == []
    finally:
        try:                                                        # orphans of a failed test: their group
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    records, _ = read_journal(out / "cases.jsonl")
    assert 1 <= len(records) < N_SLOW


def test_failed_cases_exit_1_with_the_count(tmp_path):
    # f_min_hz = 2000 Hz is in its own range but above study.f_max_hz = 1000 Hz: a case that fails when it runs
    spec = tmp_path / "f.toml"
    spec.write_text('[sweep]\nname = "f"\n[grid]\nconcept = ["c3", "c4"]\n"study.f_min_hz" = [100.0, 2000.0]\n')
    r = run_cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet")
    assert r.returncode == 1, r.stderr
    assert "2 of 4 cases failed" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "failed     2" in r.stdout
    r = run_cli("sweep", str(spec), "--out", str(tmp_path / "o2"), "--json")
    assert r.returncode == 1 and "2 of 4 cases failed" in r.stderr
    rows = json.loads(r.stdout)["rows"]
    assert [x["status"] for x in rows] == ["ok", "failed", "ok", "failed"]
    assert all("f_max_hz" in x["error"] for x in rows if x["status"] == "failed")
    # every case ran: exit 0
    spec.write_text('[sweep]\nname = "f"\n[grid]\nconcept = ["c3", "c4"]\n')
    r = run_cli("sweep", str(spec), "--out", str(tmp_path / "o3"), "--quiet")
    assert r.returncode == 0 and r.stderr == ""


BAD_GRID = [  # (kind, grid key, TOML value text, text the message must hold)
    ("frequency", "concept", '"c9"', "'c9'"),
    ("frequency", "mesh_hz", '"fast"', "'fast'"),
    ("frequency", "mesh_hz", "-300.0", "-300.0"),
    ("frequency", "mesh_hz", "inf", "inf"),
    ("frequency", "variant", '"double"', "'double'"),
    ("frequency", '"rotor.bearing_k_n_per_m"', "-1.0e7", "-10000000.0"),
    ("frequency", '"rotor.shaft_radius_m"', "inf", "inf"),
    ("fxlms", "snr_err_db", "-inf", "-inf"),
    ("fxlms", "mu_fraction", "1.5", "1.5"),
    ("fxlms", "mu_fraction", "0.0", "0.0"),
    ("fxlms", "mu", "-1.0", "-1.0"),
    ("fxlms", "duration_s", "inf", "inf"),
    ("fxlms", "taps", "2.5", "2.5"),
    ("fxlms", "seed", "-1", "-1"),
    ("fxlms", "form", '"iir"', "'iir'"),
    ("absorber", "target_mode", '"bending"', "'bending'"),
]


@pytest.mark.parametrize("kind, key, value, shown", BAD_GRID)
def test_bad_grid_value_refused_before_anything_runs(kind, key, value, shown, tmp_path):
    good = '"c3"' if kind != "absorber" else '"absorber"'
    text = f'[sweep]\nname = "b"\nkind = "{kind}"\n[grid]\nconcept = [{good}]\n'
    text += f"{key} = [{value}]\n" if key != "concept" else ""
    text = text.replace("concept = [\"c3\"]\n", f"concept = [{value}]\n") if key == "concept" else text
    f = tmp_path / "b.toml"
    f.write_text(text)
    r = run_cli("sweep", str(f), "--out", str(tmp_path / "o"), "--quiet")
    assert r.returncode == 2, (r.stdout, r.stderr)
    line = r.stderr.strip()
    assert len(line.splitlines()) == 1 and "Traceback" not in line
    assert f"[grid] {key.strip(chr(34))}" in line and shown in line, line
    assert not (tmp_path / "o").exists()                            # nothing ran, nothing written


def test_grid_checks_in_load_spec():
    base = {"sweep": {"name": "x", "kind": "fxlms"}, "grid": {"concept": ["c3"]}}
    with pytest.raises(InputError, match=r"not both"):
        load_spec({**base, "grid": {"concept": ["c3"], "mu": [1.0]}, "fixed": {"mu_fraction": 0.2}})
    with pytest.raises(InputError, match=r"\[fixed\] snr_ref_db: -inf"):
        load_spec({**base, "fixed": {"snr_ref_db": -math.inf}})
    # allowed values pass, inf where the key allows it
    spec = load_spec({**base, "grid": {"concept": ["c3", "c4"], "snr_err_db": [20.0, math.inf],
                                       "mu_fraction": [0.05, 0.9]}})
    ids = [case_id(c) for c in spec.cases()]
    assert len(set(ids)) == 8
    # the id of an inf case is the one of its JSON with inf written "inf"
    import hashlib

    assert spec.cases()[2]["snr_err_db"] == math.inf
    text = '{"concept":"c3","kind":"fxlms","mu_fraction":0.9,"snr_err_db":20.0}'
    assert case_id(spec.cases()[1]) == hashlib.sha256(text.encode()).hexdigest()[:12]
    text = '{"concept":"c3","kind":"fxlms","mu_fraction":0.05,"snr_err_db":"inf"}'
    assert case_id(spec.cases()[2]) == hashlib.sha256(text.encode()).hexdigest()[:12]
    assert json.loads(json.dumps(spec.to_dict(), allow_nan=False))["grid"]["snr_err_db"] == [20.0, "inf"]


def test_mu_fraction_scales_the_computed_bound():
    base = {"kind": "fxlms", "concept": "c3", "duration_s": 0.2, "seed": 1}
    a = run_case({**base, "mu_fraction": 0.1})
    b = run_case({**base, "mu_fraction": 0.4})
    assert a["mu_max"] == pytest.approx(b["mu_max"], rel=1e-12)
    assert a["mu"] == pytest.approx(0.1 * a["mu_max"], rel=1e-12)
    assert b["mu"] == pytest.approx(0.4 * b["mu_max"], rel=1e-12)
    with pytest.raises(InputError, match="not both"):
        run_case({**base, "mu_fraction": 0.1, "mu": 1.0})


@pytest.mark.parametrize("threads", [None, "2"])
def test_workers_run_blas_on_one_thread_unless_asked(threads, monkeypatch):
    if threads is None:
        monkeypatch.delenv("AVC_BLAS_THREADS", raising=False)
    else:
        monkeypatch.setenv("AVC_BLAS_THREADS", threads)
    from avc.sweep import single_thread_blas_env

    pool = local_pool(1)
    try:
        with single_thread_blas_env():
            info = pool.submit(worker_blas_threads).result(timeout=120)
    finally:
        pool.shutdown()
    assert info["ppid"] == os.getpid() and info["pid"] != os.getpid()
    assert info["max_threads"] == (1 if threads is None else int(threads))


def test_summary_table_shows_result_columns(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nname = "s"\nkind = "fxlms"\n[grid]\nconcept = ["c3", "c4"]\n'
                    '[fixed]\nduration_s = 0.3\nmu_fraction = 0.3\n')
    r = run_cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet", "--workers", "1")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    header = next(x for x in lines if x.startswith("id "))
    cols = header.split()
    for c in ("concept", "attenuation_db", "force_n", "power_va"):
        assert c in cols, header
    rows = lines[lines.index(header) + 2:]
    ref = run_case({"kind": "fxlms", "concept": "c3", "duration_s": 0.3, "mu_fraction": 0.3})
    first = dict(zip(cols, rows[0].split()))
    assert float(first["force_n"]) == pytest.approx(ref["force_n"], rel=1e-4)   # printed to 5 digits
    assert float(first["attenuation_db"]) == pytest.approx(ref["attenuation_db"], rel=1e-4)


def test_sigterm_does_not_wait_for_a_running_case(tmp_path):
    """The paper's 75-DOF rotor (milliseconds) and its shaft elements split 64 times (dense eigh of
    thousands of DOF: about 40 s on this machine): a SIGTERM once the short case is in the journal
    ends the sweep without waiting for the long one."""
    spec = tmp_path / "long.toml"
    spec.write_text('[sweep]\nname = "long"\n[grid]\n"rotor.element_refinement" = [1, 64]\n'
                    '[fixed]\nconcept = "c3"\n')
    out = tmp_path / "o"
    proc = _start(str(spec), out)
    try:
        kids = _wait_for_lines(proc, out / "cases.jsonl")
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        stop_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 143, err
    assert stop_s < STOP_BOUND_S, stop_s
    assert _wait_gone(kids) == []
    records, _ = read_journal(out / "cases.jsonl")
    assert [r["case"]["rotor.element_refinement"] for r in records.values()] == [1]
