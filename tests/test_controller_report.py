"""The controller benchmarks' report and command: each verdict branch from made-up cells, the plotted data
and axis units, the report folder, ``avc controllers`` and its bad input."""
from __future__ import annotations

import json
from dataclasses import asdict, replace

import numpy as np
import pytest

from avc.report import controllers as rep
from avc.studies import controllers as cb
from conftest import run_cli


def _bench(cells, edges=(), variants=("fxlms-nb", "nfxlms-nb"), conditions=("nominal", "phase-60")):
    return cb.ControllerBenchmark(
        settings=dict(concept="c4", mesh_hz=300.0, duration_s=1.0, seed=0, quick=True),
        variants=tuple(asdict(cb.DEFAULT_VARIANTS[v]) for v in variants),
        conditions=tuple(asdict(cb.DEFAULT_CONDITIONS[c]) for c in conditions),
        cells=tuple(cells), edges=tuple(edges), not_covered=cb.NOT_COVERED)


def _cell(v, c, **kw):
    return cb.BenchmarkCell(v, c, **kw)


@pytest.mark.parametrize("tau_n, words", [(0.05, "converges 2.3x faster than fxlms-nb at phase-60"),
                                          (0.3, "converges 2.6x slower than fxlms-nb at phase-60"),
                                          (0.12, "converge at the same rate within 20%")])
def test_speed_verdict_branches(tau_n, words):
    b = _bench([_cell("fxlms-nb", "nominal"), _cell("nfxlms-nb", "nominal"),
                _cell("fxlms-nb", "phase-60", tau_fit_s=0.115), _cell("nfxlms-nb", "phase-60", tau_fit_s=tau_n)])
    (v,) = rep.speed_verdicts(b)
    assert v.startswith("nfxlms-nb") and words in v


def test_speed_verdict_without_a_time_constant_and_on_nominal_only():
    b = _bench([_cell("fxlms-nb", "nominal", converged_s=0.2), _cell("nfxlms-nb", "nominal", grew=True)],
               conditions=("nominal",))
    (v,) = rep.speed_verdicts(b)
    assert "at nominal: not compared: nfxlms-nb has no time constant" in v


@pytest.mark.parametrize("tau_m, words", [(0.04, "mfxlms-nb converges 3.0x faster than fxlms-nb at phase-60 (model "
                                                 "phase error 60 deg) (time constant 0.04 s against 0.12 s; the "
                                                 "exact loops' adaptation poles predict 4.0x faster (tau 0.025 s "
                                                 "against 0.1 s))."),
                                          (0.3, "mfxlms-nb converges 2.5x slower than fxlms-nb at phase-60")])
def test_update_verdict_quotes_the_cells_and_their_theory(tau_m, words):
    b = _bench([_cell("fxlms-nb", "nominal", grew=True), _cell("mfxlms-nb", "nominal", tau_fit_s=0.01),
                _cell("fxlms-nb", "phase-60", tau_fit_s=0.12, tau_eigen_s=0.1),
                _cell("mfxlms-nb", "phase-60", tau_fit_s=tau_m, tau_eigen_s=0.025)], variants=("fxlms-nb", "mfxlms-nb"))
    nominal, at60 = rep.update_verdicts(b)
    assert nominal == ("mfxlms-nb and fxlms-nb at nominal (exact model, constant speed, no noise): not compared: "
                       "fxlms-nb has no time constant there (it grew).")
    assert words in at60
    # a model start-up slower than the adaptation pole is the prediction instead
    slow = replace(b.cells[3], tau_path_s=0.2)
    (_, at60) = rep.update_verdicts(replace(b, cells=b.cells[:3] + (slow,)))
    assert ("its model's start-up transient (slower than its adaptation pole, 0.025 s) and the reference's "
            "adaptation pole predict 2.0x slower (tau 0.2 s against 0.1 s)") in at60
    # FxLMS variants get none, nor a matrix without the reference variant
    assert rep.update_verdicts(_bench([_cell("fxlms-nb", "nominal"), _cell("nfxlms-nb", "nominal")],
                                      conditions=("nominal",))) == []
    assert rep.update_verdicts(_bench([_cell("nfxlms-nb", "nominal"), _cell("mfxlms-nb", "nominal")],
                                      variants=("nfxlms-nb", "mfxlms-nb"), conditions=("nominal",))) == []


@pytest.mark.parametrize("f_n, words", [(0.45, "needs 0.82x the RMS force of fxlms-nb at nominal, less"),
                                        (0.70, "needs 1.27x the RMS force of fxlms-nb at nominal (for"),
                                        (0.56, "need the same RMS force within 10% at nominal")])
def test_effort_verdict_branches(f_n, words):
    b = _bench([_cell("fxlms-nb", "nominal", force_rms_n=0.55, attenuation_db=80.0),
                _cell("nfxlms-nb", "nominal", force_rms_n=f_n, attenuation_db=20.0)], conditions=("nominal",))
    (v,) = rep.effort_verdicts(b)
    assert v.startswith("nfxlms-nb") and words in v and "20.0 dB against 80.0 dB" in v
    assert rep.effort_verdicts(_bench([_cell("fxlms-nb", "nominal"), _cell("nfxlms-nb", "nominal")],
                                      conditions=("nominal",))) == []


def test_robustness_verdict_branches():
    b = _bench([_cell("fxlms-nb", "nominal"), _cell("nfxlms-nb", "nominal"),
                _cell("fxlms-nb", "phase-60", grew=True, diverged=True), _cell("nfxlms-nb", "phase-60")])
    assert rep.robustness_verdicts(b) == ["at phase-60, 1 of 2 variants do not converge: fxlms-nb (diverged)."]
    ok = _bench([_cell("fxlms-nb", "nominal"), _cell("nfxlms-nb", "nominal"), _cell("fxlms-nb", "phase-60"),
                 _cell("nfxlms-nb", "phase-60")])
    assert rep.robustness_verdicts(ok) == ["at phase-60, every variant converges (2)."]


def test_theory_verdict_branches():
    cells = [_cell("fxlms-nb", "nominal", tau_fit_s=0.10, tau_eigen_s=0.101, tau_small_mu_s=0.10),
             _cell("nfxlms-nb", "nominal", tau_fit_s=0.10, tau_eigen_s=0.099, tau_small_mu_s=0.07),
             _cell("fxlms-nb", "phase-60", attenuation_db=20.1, attenuation_theory_db=20.0),
             _cell("nfxlms-nb", "phase-60", attenuation_db=18.0, attenuation_theory_db=20.0),
             ]
    v = rep.theory_verdicts(_bench(cells))
    assert "within 20% of the exact loop's adaptation pole in 2 of 2 cells" in v[0]
    assert "first-order (small-mu) formula in 1 of 2 cells (largest deviation +43%, nfxlms-nb at nominal)" in v[1]
    assert "20.1 dB agrees with the leak's closed form 20.0 dB" in v[2]
    assert "18.0 dB departs from the leak's closed form 20.0 dB (-2.00 dB" in v[3]
    grew = rep.theory_verdicts(_bench([replace(cells[3], grew=True)]))
    assert grew == ["nfxlms-nb at phase-60: grew, so the leak's closed form (20.0 dB) is not reached."]


def test_edge_verdict_branches():
    e = [cb.EdgeResult("fxlms-nb", 89.1, 88.1, 90.0, 87.1, 7), cb.EdgeResult("nfxlms-nb", 70.0, 69.0, 71.0, None, 7),
         cb.EdgeResult("leaky-nb", None, None, None, None, 1),
         cb.EdgeResult("leaky-nb", 94.7, 93.8, 95.6, 94.1, 7, leak=1e-3),
         cb.EdgeResult("leaky-nb", 88.0, 87.0, 89.0, 88.2, 7, leak=1e-3)]
    v = rep.edge_verdicts(_bench([], edges=e))
    assert v[0].endswith("88.1-90.0 deg, beside 87.1 deg for the exact loop): the 90 deg rule holds.")
    assert v[1].endswith("outside 80-100 deg: not the 90 deg rule.")
    assert v[2].startswith("leaky-nb: no edge between 60 and 120 deg")
    assert v[3].endswith("93.8-95.6 deg, beside 94.1 deg for the exact loop): past 90 deg, where the leak moves it.")
    assert v[4].endswith("): not past 90 deg, though a leak moves the edge beyond it.")


@pytest.fixture(scope="module")
def bench():
    import avc

    return avc.controller_benchmark(avc.load_scenario(), ["fxlms-nb", "leaky-nb"], ["nominal", "phase-60"],
                                    quick=True, edges=False)


def test_heatmap_plots_the_grid_with_its_unit(bench):
    fig = rep.heatmap_figure(bench, "attenuation_db")
    ax, cbar = fig.axes
    data = ax.images[0].get_array()
    assert np.allclose(data.filled(np.nan), bench.grid("attenuation_db"), equal_nan=True)
    assert cbar.get_ylabel() == "attenuation_db [dB]"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["nominal", "phase-60"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["fxlms-nb", "leaky-nb"]


def test_curves_plot_the_cells_envelopes(bench):
    fig = rep.curves_figure(bench)
    axes = fig.axes
    assert [a.get_title() for a in axes] == ["nominal", "phase-60"]
    line = axes[1].get_lines()[0]
    c = bench.cell("fxlms-nb", "phase-60")
    assert np.array_equal(line.get_xdata(), c.curve_t_s) and np.array_equal(line.get_ydata(), c.curve_db)
    assert axes[-1].get_xlabel() == "time [s]" and "dB re 1 m/s^2" in axes[0].get_ylabel()


def test_report_folder(bench, tmp_path):
    files = rep.write_report(bench, tmp_path / "r")
    assert {"report.md", "controllers.json", "timing.json", "curves.png", "heatmap_attenuation_db.png"} <= set(files)
    assert (tmp_path / "r" / "controllers.json").read_text() == bench.to_json()
    md = (tmp_path / "r" / "report.md").read_text()
    for v in rep.verdicts(bench):
        assert v in md
    assert "modified FxLMS" in md and "![attenuation_db](heatmap_attenuation_db.png)" in md
    assert "heatmap_misadjustment.png" not in files      # no cell under sensor noise: no empty map


def test_cli_quick_json_and_out_then_resume(tmp_path):
    out = tmp_path / "c"
    r = run_cli("controllers", "--quick", "--variants", "fxlms-nb,leaky-nb", "--conditions", "nominal,phase-60",
                "--no-edges", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert len(doc["cells"]) == 4 and (out / "cells.jsonl").exists() and (out / "report.md").exists()
    again = run_cli("controllers", "--quick", "--variants", "fxlms-nb,leaky-nb", "--conditions", "nominal,phase-60",
                    "--no-edges", "--out", str(out))
    assert again.returncode == 2 and "--out:" in again.stderr and "--resume" in again.stderr
    res = run_cli("controllers", "--quick", "--variants", "fxlms-nb,leaky-nb", "--conditions", "nominal,phase-60",
                  "--no-edges", "--out", str(out), "--resume")
    assert res.returncode == 0 and "0 run, 4 from the journal" in res.stdout
    assert "verdicts:" in res.stdout


@pytest.mark.parametrize("args, flag", [(["--variants", "nope"], "--variants"),
                                        (["--mesh-hz", "0"], "--mesh-hz"),
                                        (["--duration-s", "-1"], "--duration-s"),
                                        (["--workers", "0"], "--workers"),
                                        (["--resume"], "--resume")])
def test_cli_bad_input_is_one_line(args, flag):
    r = run_cli("controllers", "--quick", "--no-edges", *args)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and f"error: {flag}:" in r.stderr
    assert "Traceback" not in r.stderr


def test_bench_controllers_checks_its_cells_against_avc_fxlms():
    """benchmarks/bench_controllers.py: the matrix's cells repeated through ``avc fxlms --json`` give the
    same attenuation (relative 1e-9) and divergence; the row reports both rates."""
    from benchmarks import bench_controllers

    (row,) = bench_controllers.run(quick=True)
    assert row["ok"] and row["max_rel_attenuation_difference"] < 1e-9
    assert row["samples_per_s"] > 0 and row["baseline_samples_per_s"] > 0 and row["cells_per_min"] > 0
