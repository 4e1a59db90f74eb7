"""``avc bench``: the JSON shape and the answer checks (speed itself is only measured, never asserted)."""
import json

import pytest


def test_bench_json_shape_and_answers(cli, baseline):
    """The rows' numbers: the rate is the points it claims over the time it reports, and the 3/4
    cross-point it found is where python-control's required forces of concepts 3 and 4 are equal."""
    import control
    import numpy as np

    from plant.modal import state_space
    from plant.rotor import modal_plant

    r = cli("bench", "--only", "bench_frequency", "--quick", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert {"platform", "cpu", "cores", "numpy", "numba"} <= set(js["machine"])
    assert len(js["results"]) == 2
    for row in js["results"]:
        assert {"name", "samples_per_s", "baseline", "baseline_samples_per_s", "ratio", "compile_s", "ok"} <= set(row)
        assert row["ok"] is True and row["samples_per_s"] > 0 and row["baseline_samples_per_s"] > 0
        # the ratio is the speed-up in the same units as the two rates
        assert row["ratio"] == pytest.approx(row["samples_per_s"] / row["baseline_samples_per_s"], rel=1e-9)
        # the benchmark checked its answer against the baseline it timed
        assert row["max_rel_err_vs_baseline"] < 1e-6
        assert row["samples_per_s"] * row["wall_s"] == pytest.approx(901 * 5, rel=1e-9)
    fc = js["results"][0]["crosspoint_hz"]
    w = np.array([2 * np.pi * fc])
    force = {}
    for c in ("c3", "c4"):               # -H_te / H_c at the housing: the force that cancels the TE's line
        h = np.asarray(control.frequency_response(state_space(modal_plant(baseline.rotor, c)), w).complex)
        force[c] = abs(h[0, 0, 0] / h[0, 1, 0])
    assert 400 < fc < 700 and force["c3"] / force["c4"] == pytest.approx(1.0, abs=1e-3)


def test_bench_unknown_name_exit_2(cli):
    r = cli("bench", "--only", "bench_warp")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "bench_warp" in r.stderr


def test_bench_stability_times_both_bounds_and_checks_them(cli):
    """bench_stability's rows compare two computations that both ran: the structured mu_max lies strictly
    above the former dense bisection's (which stops below the bound) and within its 0.1 %, for the single
    concepts and the pair. (Before: the plant's memo answered every call after the first, the 'former'
    one included, so it printed 0 ms against 0 ms and compared the new bound with itself.)"""
    r = cli("bench", "--only", "bench_stability", "--quick", "--json")
    assert r.returncode == 0, r.stderr
    (row,) = json.loads(r.stdout)["results"]
    cases = row["cases"]
    assert row["ok"] is True and {c["concept"] for c in cases} == {"c3", "c4", "c3+c4"}
    for c in cases:
        assert c["new_ms"] > 0 and c["old_ms"] > 0
        assert 0 < c["mu_max"] / c["mu_max_old"] - 1 <= 1e-3


def test_bench_skips_a_row_whose_extra_is_missing(cli, tmp_path, monkeypatch):
    """The README's install has no dask: bench_sweep's Dask row is skipped with a note, its local-pool
    row still runs and checks its answer, and avc bench exits 0 (the simulated missing module: a
    ``dask`` package on the benchmark's path whose import fails)."""
    fake = tmp_path / "dask"
    fake.mkdir()
    (fake / "__init__.py").write_text('raise ImportError("No module named \'dask\' (simulated)")\n')
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    r = cli("bench", "--only", "bench_sweep", "--quick", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["results"]
    assert len(rows) == 2
    ran, skipped = rows
    assert "dask" in skipped["skipped"] and skipped.get("samples_per_s") is None
    assert ran["ok"] is True and "skipped" not in ran
    assert ran["samples_per_s"] * ran["wall_s"] == pytest.approx(8, rel=1e-9)        # the 8 quick cases


def test_bench_exit_status_counts_the_checks_that_ran(monkeypatch, capsys):
    from benchmarks._common import bench_main

    skipped = {"name": "b", "ok": None, "skipped": "extra missing"}
    assert bench_main(lambda quick: [{"name": "a", "ok": True}, skipped], str, "doc", []) == 0
    assert bench_main(lambda quick: [{"name": "a", "ok": False}, skipped], str, "doc", []) == 1
