"""avc sweep: grid expansion and ids, local pool vs serial loop vs Dask LocalCluster (exact),
kill + resume, failing cases, bad specs and output folders."""
from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from avc.studies.cases import run_case
from avc.errors import InputError
from avc.io import to_jsonable
from avc.sweep import case_id, load_spec, read_journal, run_one, run_sweep
from conftest import run_cli

SMALL = {  # 2 x 3 x 2 = 12 frequency cases at the paper's 75 DOF
    "sweep": {"name": "small"},
    "grid": {"concept": ["c3", "c4"], "mesh_hz": [200.0, 300.0, 450.0],
             "rotor.shaft_radius_m": [4.76e-3, 6.35e-3]},
    "fixed": {"variant": "single"},
}
# refined FE mesh (eigh of a few hundred DOF): here a multithreaded BLAS would change the last digits
REFINED = {
    "sweep": {"name": "refined"},
    "grid": {"concept": ["c3", "c4"], "mesh_hz": [250.0, 500.0, 750.0], "rotor.element_refinement": [1, 8]},
}


def _metrics(row_or_result, case):
    return {k: v for k, v in row_or_result.items() if k not in case and k not in ("id", "status", "error")}


def _journal_lines(path):
    data = Path(path).read_bytes()
    assert data == b"" or data.endswith(b"\n"), "torn final line"
    return [json.loads(line) for line in data.splitlines()]


def _write_spec(path, text):
    path.write_text(text)
    return str(path)


# ----------------------------------------------------------------------------------- grid and ids

def test_grid_order_count_and_ids(tmp_path):
    spec = load_spec({"sweep": {"name": "g"}, "grid": {"concept": ["c3", "c4", "c2"], "mesh_hz": [100.0, 200.0]},
                      "fixed": {"variant": "reaction"}})
    cases = spec.cases()
    assert spec.n_cases == len(cases) == 6
    assert [(c["concept"], c["mesh_hz"]) for c in cases] == [
        ("c3", 100.0), ("c3", 200.0), ("c4", 100.0), ("c4", 200.0), ("c2", 100.0), ("c2", 200.0)]
    assert all(c["kind"] == "frequency" and c["variant"] == "reaction" for c in cases)
    # the id is the SHA-256 of the sorted-key compact JSON, independent of the dict's key order
    text = '{"concept":"c3","kind":"frequency","mesh_hz":100.0,"variant":"reaction"}'
    assert case_id(cases[0]) == hashlib.sha256(text.encode()).hexdigest()[:12]
    assert case_id(dict(reversed(list(cases[0].items())))) == case_id(cases[0])
    assert len({case_id(c) for c in cases}) == 6
    assert case_id({**cases[0], "mesh_hz": 100}) != case_id(cases[0])   # int and float are different cases
    # the same spec from a TOML file: same cases, same ids
    f = _write_spec(tmp_path / "g.toml", '[sweep]\nname = "g"\n[grid]\nconcept = ["c3", "c4", "c2"]\n'
                                         'mesh_hz = [100.0, 200.0]\n[fixed]\nvariant = "reaction"\n')
    assert [case_id(c) for c in load_spec(f).cases()] == [case_id(c) for c in cases]
    # the shipped example: 2 concepts x 5 mesh frequencies x 2 radii
    from avc.scenario import builtin_path

    ex = load_spec(builtin_path("sweep_example"))
    assert ex.n_cases == 20 and len({case_id(c) for c in ex.cases()}) == 20
    assert ex.cases()[1]["rotor.shaft_radius_m"] == 6.35e-3 and ex.cases()[2]["mesh_hz"] == 300.0


@pytest.mark.parametrize("spec, key", [
    ({"sweep": {"name": "x"}, "grid": {"mesh_hz": [1.0]}, "extra": {}}, "[extra]"),
    ({"sweep": {"name": "x"}, "grid": {"mesh_hz": []}}, "mesh_hz"),
    ({"sweep": {"name": "x"}, "grid": {"mesh_hz": 300.0}}, "mesh_hz"),
    ({"sweep": {"name": "x"}, "grid": {"rotor.no_such_key": [1.0]}}, "rotor.no_such_key"),
    ({"sweep": {"name": "x", "kind": "nope"}, "grid": {"mesh_hz": [1.0]}}, "kind"),
    ({"sweep": {"name": "x", "colour": 1}, "grid": {"mesh_hz": [1.0]}}, "colour"),
    ({"sweep": {"name": "x"}, "grid": {"mesh_hz": [1.0]}, "fixed": {"mesh_hz": 2.0}}, "mesh_hz"),
    ({"sweep": {"name": "x"}, "grid": {"mesh_hz": [1.0, 1.0]}}, "mesh_hz"),
    ({"sweep": {"name": "x"}, "grid": {"mesh_hz": [float("nan")]}}, "mesh_hz"),
    ({"sweep": {"name": "a/b"}, "grid": {"mesh_hz": [1.0]}}, "name"),
    ({"grid": {"mesh_hz": [1.0]}}, "[sweep]"),
    ({"sweep": {"name": "x", "scenario": "missing.toml"}, "grid": {"mesh_hz": [1.0]}}, "scenario"),
])
def test_bad_spec_names_the_key(spec, key, tmp_path):
    with pytest.raises(InputError) as exc:
        load_spec(spec, base_dir=tmp_path)
    assert key in str(exc.value) and len(str(exc.value).splitlines()) == 1


def test_bad_spec_cli_exit_2_one_line(tmp_path):
    for text, key in [('[sweep]\nname = "x"\n[grid]\nmesh_hz = []\n', "mesh_hz"),
                      ('[sweep]\nname = "x"\n[grid]\nmesh_hz = 300.0\n', "mesh_hz"),
                      ('[sweep]\nname = "x"\n[grid]\nmesh_hz = [1.0]\n[plot]\nx = 1\n', "[plot]"),
                      ('[sweep\nname = "x"\n', "not valid TOML")]:
        f = _write_spec(tmp_path / "bad.toml", text)
        r = run_cli("sweep", f, "--out", str(tmp_path / "o"), "--quiet")
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and key in r.stderr and "Traceback" not in r.stderr
        assert not (tmp_path / "o").exists()
    r = run_cli("sweep", str(tmp_path / "nope.toml"))
    assert r.returncode == 2 and "file not found" in r.stderr and len(r.stderr.strip().splitlines()) == 1


# --------------------------------------------------------------------------- executors give the same rows

@pytest.fixture(scope="module")
def local_small(tmp_path_factory):
    out = tmp_path_factory.mktemp("local_small")
    return run_sweep(SMALL, out, workers=2, progress=False)


def test_local_pool_equals_serial_loop(local_small):
    res = local_small
    spec = load_spec(SMALL)
    assert res.n_cases == res.n_done == 12 and res.n_failed == 0 and len(res.rows) == 12
    for case, row in zip(spec.cases(), res.rows):
        assert row["id"] == case_id(case) and row["status"] == "ok" and row["error"] is None
        ref = to_jsonable(run_case(dict(case)))
        assert _metrics(row, case) == _metrics(ref, case)          # exact, value by value
        assert {k: row[k] for k in case} == case
        assert row["force_n"] > 0 and row["voltage_v"] > 0
    # journal: one line per case, every line whole
    lines = _journal_lines(Path(res.out_dir) / "cases.jsonl")
    assert sorted(rec["id"] for rec in lines) == sorted(r["id"] for r in res.rows)
    # CSV and Parquet hold the same numbers in grid order
    with open(Path(res.out_dir) / "results.csv", newline="") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert [r["id"] for r in csv_rows] == [r["id"] for r in res.rows]
    assert [float(r["force_n"]) for r in csv_rows] == [r["force_n"] for r in res.rows]
    import pyarrow.parquet as pq

    table = pq.read_table(Path(res.out_dir) / "results.parquet").to_pylist()
    assert table == res.rows


@pytest.fixture(scope="module")
def dask_cluster():
    from dask.distributed import LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    yield cluster
    cluster.close()


def test_dask_equals_local(dask_cluster, local_small, tmp_path):
    res = run_sweep(SMALL, tmp_path / "dask_small", executor="dask",
                    dask_address=dask_cluster.scheduler_address, progress=False)
    assert res.n_done == 12 and res.n_failed == 0
    assert res.rows == local_small.rows                             # same rows, same order, exact values
    # the refined mesh: exact equality needs one BLAS thread per worker on both executors
    loc = run_sweep(REFINED, tmp_path / "local_ref", workers=2, progress=False)
    dsk = run_sweep(REFINED, tmp_path / "dask_ref", executor="dask",
                    dask_address=dask_cluster.scheduler_address, progress=False)
    assert loc.n_failed == 0 and len(loc.rows) == 12
    assert dsk.rows == loc.rows
    one = run_sweep(REFINED, tmp_path / "local_ref1", workers=1, progress=False)
    assert one.rows == loc.rows                                     # and on the number of workers
    # refinement changes the answer a little, not a lot
    for a, b in zip(loc.rows[0::2], loc.rows[1::2]):
        assert a["rotor.element_refinement"] == 1 and b["rotor.element_refinement"] == 8
        assert abs(a["force_n"] - b["force_n"]) < 1e-2 * abs(a["force_n"])


def test_dask_cli_json(dask_cluster, tmp_path, local_small):
    spec = tmp_path / "small.toml"
    spec.write_text('[sweep]\nname = "small"\n[grid]\nconcept = ["c3", "c4"]\nmesh_hz = [200.0, 300.0, 450.0]\n'
                    '"rotor.shaft_radius_m" = [4.76e-3, 6.35e-3]\n[fixed]\nvariant = "single"\n')
    r = run_cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--dask", dask_cluster.scheduler_address, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["n_cases"] == 12 and doc["n_failed"] == 0 and doc["out"] == str(tmp_path / "o")
    assert doc["rows"] == local_small.rows


def test_dask_bad_address_exit_2(tmp_path, monkeypatch):
    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "2s")
    f = _write_spec(tmp_path / "s.toml", '[sweep]\nname = "x"\n[grid]\nconcept = ["c3"]\n')
    r = run_cli("sweep", f, "--out", str(tmp_path / "o"), "--dask", "tcp://127.0.0.1:1", "--quiet")
    assert r.returncode == 2 and "--dask" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()                            # nothing written, a rerun needs no --resume


# ------------------------------------------------------------------------------------ kill and resume

KILL_SPEC = """[sweep]
name = "kill"
[grid]
concept = ["c3", "c4"]
mesh_hz = [150.0, 350.0, 600.0]
"rotor.element_refinement" = [8, 10]
"rotor.bearing_k_n_per_m" = [1.0e7, 2.0e7]
"""


def test_kill_midway_then_resume(tmp_path):
    spec = _write_spec(tmp_path / "kill.toml", KILL_SPEC)
    n = 2 * 3 * 2 * 2
    out = tmp_path / "out"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, "-m", "avc", "sweep", spec, "--out", str(out), "--workers", "1",
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                            start_new_session=True)
    journal = out / "cases.jsonl"
    deadline = time.monotonic() + 120
    try:
        while True:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 2:
                break
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the sweep wrote no journal lines"
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)                         # the sweep and its worker processes
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    before = _journal_lines(journal)                                # no torn line
    assert 2 <= len(before) < n, f"the kill did not land midway ({len(before)} of {n})"
    assert not (out / "results.csv").exists()

    r = run_cli("sweep", spec, "--out", str(out), "--resume", "--workers", "2", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["n_cases"] == n and doc["n_failed"] == 0 and doc["n_resumed"] == len(before)
    after = _journal_lines(journal)
    assert len(after) == n and len({rec["id"] for rec in after}) == n  # every case exactly once
    assert after[:len(before)] == before                            # nothing lost or rewritten
    with ThreadPoolExecutor(1) as pool:                             # uninterrupted (in this process: no spawn)
        ref = run_sweep(spec, tmp_path / "ref", executor=pool, progress=False)
    assert doc["rows"] == ref.rows
    # a second resume has nothing left to run and changes nothing
    r2 = run_cli("sweep", spec, "--out", str(out), "--resume", "--json")
    assert r2.returncode == 0 and json.loads(r2.stdout)["n_resumed"] == n
    assert _journal_lines(journal) == after


def test_torn_final_line_is_dropped_and_rerun(local_small, tmp_path):
    import shutil

    out = tmp_path / "torn"
    shutil.copytree(local_small.out_dir, out)
    for f in ("results.csv", "results.parquet"):
        (out / f).unlink()
    data = (out / "cases.jsonl").read_bytes()
    lines = data.splitlines(keepends=True)
    torn = b"".join(lines[:7]) + lines[7][: len(lines[7]) // 2]     # 7 whole lines and half of the 8th
    (out / "cases.jsonl").write_bytes(torn)
    records, valid = read_journal(out / "cases.jsonl")
    assert len(records) == 7 and valid == len(b"".join(lines[:7]))
    res = run_sweep(SMALL, out, resume=True, workers=2, progress=False)
    assert res.n_resumed == 7 and res.n_done == 12
    after = _journal_lines(out / "cases.jsonl")
    assert len(after) == 12 and len({r["id"] for r in after}) == 12
    assert res.rows == local_small.rows


def test_existing_out_needs_resume_and_same_spec(local_small, tmp_path):
    f = _write_spec(tmp_path / "s.toml", '[sweep]\nname = "small"\n[grid]\nconcept = ["c3"]\n')
    r = run_cli("sweep", f, "--out", local_small.out_dir, "--quiet")
    assert r.returncode == 2 and "resume the sweep or give another folder" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = run_cli("sweep", f, "--out", local_small.out_dir, "--resume", "--quiet")   # a different spec
    assert r.returncode == 2 and "different spec" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert len(_journal_lines(Path(local_small.out_dir) / "cases.jsonl")) == 12   # untouched


# ------------------------------------------------------------------------------------------ failures

def test_failing_cases_recorded_others_finish(tmp_path):
    # every value is in its key's range (bad values are refused before anything runs: test_sweep_signals),
    # but study.f_min_hz = 2000 Hz lies above study.f_max_hz = 1000 Hz: those cases fail when they run
    spec = _write_spec(tmp_path / "f.toml", '[sweep]\nname = "fail"\n[grid]\nconcept = ["c3", "c4"]\n'
                                            '"study.f_min_hz" = [100.0, 2000.0]\nmesh_hz = [300.0, 450.0]\n')
    r = run_cli("sweep", spec, "--out", str(tmp_path / "o"), "--json")
    assert r.returncode == 1, r.stderr                              # some cases failed
    assert "4 of 8 cases failed" in r.stderr
    doc = json.loads(r.stdout)
    rows = doc["rows"]
    assert doc["n_cases"] == 8 and doc["n_failed"] == 4
    ok = [x for x in rows if x["status"] == "ok"]
    assert len(ok) == 4 and all(x["study.f_min_hz"] == 100.0 for x in ok)
    for x in ok:
        ref = to_jsonable(run_case({"kind": "frequency", "concept": x["concept"], "study.f_min_hz": 100.0,
                                    "mesh_hz": x["mesh_hz"]}))
        assert x["force_n"] == ref["force_n"] and x["si_db"] == ref["si_db"]
    bad = [x for x in rows if x["status"] == "failed"]
    assert all(x["study.f_min_hz"] == 2000.0 and "f_max_hz" in x["error"] for x in bad)
    assert all(x["force_n"] is None and x["si_db"] is None and set(x) == set(ok[0]) for x in bad)
    # the human summary says how many failed
    r = run_cli("sweep", spec, "--out", str(tmp_path / "o2"), "--quiet")
    assert r.returncode == 1 and "failed     4" in r.stdout and "cases      8" in r.stdout
    with open(tmp_path / "o2" / "results.csv", newline="") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(csv_rows) == 8 and sum(x["status"] == "failed" for x in csv_rows) == 4
    assert all("nan" not in v.lower() for x in csv_rows for v in x.values())


def test_diverged_and_crashing_cases(monkeypatch, tmp_path):
    """A result with diverged: true is a failure with its reason; the metrics are kept."""
    import avc.studies.cases

    def fake(case, scenario_path=None):
        if case["mu"] > 0.5:
            return {**case, "diverged": True, "reason": f"mu={case['mu']} above the stability bound", "e_rms": None}
        if case["mu"] == 0.05:
            raise ZeroDivisionError("boom")
        return {**case, "diverged": False, "e_rms": 2.0 * case["mu"]}

    monkeypatch.setattr(avc.studies.cases, "run_case", fake)
    spec = {"sweep": {"name": "fx", "kind": "fxlms"}, "grid": {"mu": [0.1, 0.9, 0.05, 0.25]}}
    rec = run_one({"kind": "fxlms", "mu": 0.9})
    assert rec["status"] == "failed" and rec["error"] == "mu=0.9 above the stability bound"
    with ThreadPoolExecutor(2) as pool:                             # in-process, so the monkeypatch holds
        res = run_sweep(spec, tmp_path / "o", executor=pool, progress=False)
    assert [r["status"] for r in res.rows] == ["ok", "failed", "failed", "ok"]
    assert [r["e_rms"] for r in res.rows] == [0.2, None, None, 0.5]
    assert res.rows[1]["diverged"] is True and res.rows[2]["error"] == "ZeroDivisionError: boom"
    assert res.n_failed == 2 and res.n_done == 4


def test_scenario_relative_to_spec_and_digest(tmp_path):
    (tmp_path / "specs").mkdir()
    scn = tmp_path / "specs" / "stiff.toml"
    scn.write_text('name = "stiff"\n[rotor]\nbearing_k_n_per_m = 4.0e7\n')
    spec = _write_spec(tmp_path / "specs" / "s.toml", '[sweep]\nname = "rel"\nscenario = "stiff.toml"\n'
                                                      '[grid]\nconcept = ["c3", "c4"]\nmesh_hz = [300.0]\n')
    res = run_sweep(spec, tmp_path / "o", workers=1, progress=False)
    for row, case in zip(res.rows, load_spec(spec).cases()):
        ref = to_jsonable(run_case(dict(case), scenario_path=str(scn)))
        base = to_jsonable(run_case(dict(case)))
        assert row["force_n"] == ref["force_n"] and row["force_n"] != base["force_n"]
    # editing the scenario file makes the old output a different sweep
    scn.write_text('name = "stiff"\n[rotor]\nbearing_k_n_per_m = 5.0e7\n')
    with pytest.raises(InputError, match="different spec or scenario"):
        run_sweep(spec, tmp_path / "o", resume=True, progress=False)


def test_without_pyarrow_or_dask(local_small, tmp_path, monkeypatch):
    from avc.sweep import write_results

    monkeypatch.setitem(sys.modules, "pyarrow", None)             # import pyarrow -> ImportError
    files = write_results(tmp_path, local_small.rows)
    assert [Path(f).name for f in files] == ["results.csv", "results.json"]
    assert json.loads((tmp_path / "results.json").read_text()) == local_small.rows
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(InputError, match=r"pip install avc\[dask\]"):
        run_sweep(SMALL, tmp_path / "o", executor="dask", dask_address="tcp://127.0.0.1:8786", progress=False)
    assert not (tmp_path / "o").exists()


def test_fxlms_kind_sweep_matches_compare_metrics_and_the_frequency_domain(tmp_path):
    """A time-domain sweep (the same metrics as avc compare): 2 concepts x 2 phase errors, local pool;
    rows equal in-process run_case, and the converged forces match the frequency-domain kind (1 %)."""
    spec = {"sweep": {"name": "fx", "kind": "fxlms"},
            "grid": {"concept": ["c3", "c4"], "model_phase_error_deg": [0.0, 60.0]},
            "fixed": {"mesh_hz": 300.0, "duration_s": 0.5, "snr_err_db": 40.0, "seed": 3}}
    res = run_sweep(spec, tmp_path / "o", workers=2, progress=False)
    assert res.n_done == 4 and res.n_failed == 0
    for case, row in zip(load_spec(spec).cases(), res.rows):
        assert _metrics(row, case) == _metrics(to_jsonable(run_case(dict(case))), case)
        fd = run_case({"kind": "frequency", "concept": case["concept"], "mesh_hz": 300.0})
        assert row["force_n"] == pytest.approx(fd["force_n"], rel=0.01)
        assert row["attenuation_db"] > 40.0 and row["within_limits"] is True and row["diverged"] is False
    # a 60 deg model error (|phi| < 90 deg) converges to the same force as the exact model (fxlms.md 1)
    by = {(r["concept"], r["model_phase_error_deg"]): r for r in res.rows}
    for c in ("c3", "c4"):
        assert by[(c, 60.0)]["force_n"] == pytest.approx(by[(c, 0.0)]["force_n"], rel=1e-3)
