"""``avc bench``: the JSON shape and the answer checks (speed itself is only measured, never asserted)."""
import json

import pytest


def test_bench_json_shape_and_answers(cli):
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
