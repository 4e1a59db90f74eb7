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
