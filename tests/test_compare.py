"""``avc compare``: the report folder, the cross-check of both halves, reproducibility, bad input."""
import json

import pytest

from avc.io import atomic_dir


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("cmp") / "rep"
    r = run_cli("compare", "--mesh-hz", "300,800", "--duration-s", "0.6", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, r


def test_report_folder_and_table(report):
    out, r = report
    names = {p.name for p in out.iterdir()}
    assert {"summary.json", "summary.csv", "report.md", "scenario.toml", "convergence.png", "force_vs_frequency.png",
            "piezo_vs_frequency.png", "residual_spectra.png", "absorber_vs_active.png"} <= names
    assert not [n for n in names if n.startswith(".")]
    js = json.loads((out / "summary.json").read_text())
    assert len(js["rows"]) == 6 * 3          # 300, 800 Hz and the absorber's tuning point (torsion mode)
    assert {r_["concept"] for r_ in js["rows"]} == {"c1_torque", "c1_force", "c2", "c3", "c4", "absorber"}
    md = (out / "report.md").read_text()
    for png in ("convergence.png", "force_vs_frequency.png", "absorber_vs_active.png"):
        assert f"]({png})" in md
    assert len((out / "summary.csv").read_text().splitlines()) == 19 + 2 * 3   # + the pairs c3+c4, c1_force+c4
    assert "verdicts:" in r.stdout and "lowest force" in r.stdout and "4 shaft" in r.stdout


def test_fxlms_force_equals_frequency_domain_force(report):
    """Both halves of the project agree: converged FxLMS force = Eq. 13 force within 1 %."""
    js = json.loads((report[0] / "summary.json").read_text())
    for row in js["rows"]:
        if row["concept"] == "absorber":
            assert row["force_n"] == 0.0 and row["power_va"] == 0.0
            # against the rotor without it: the uncontrolled level of the active concepts' baseline plant, up to
            # the absorber model's dropped modes above 25 kHz (their static part has no acceleration: < 1e-3 dB)
            c4 = next(r for r in js["rows"] if r["concept"] == "c4" and r["mesh_hz"] == row["mesh_hz"])
            # (on the lightly damped torsion mode the 0.6 s FxLMS run's start-up transient is not quite gone)
            tol = 0.01 if row["on_absorber_tuning"] else 1e-3
            assert row["uncontrolled_db"] == pytest.approx(c4["uncontrolled_db"], abs=tol)
            assert row["attenuation_db"] == pytest.approx(row["uncontrolled_db"] - row["residual_db"], abs=1e-9)
            if not row["on_absorber_tuning"]:
                assert abs(row["attenuation_vs_locked_db"]) < 0.01  # tuned to ~190 Hz: no effect on a forced line
            continue
        if row["converged_s"] is None:
            # still converging after 0.6 s: the torque concepts (slow at 800 Hz) and the torsion-mode point;
            # said so, and never "at the floor" (test_honest_verdicts)
            assert row["concept"] in ("c1_torque", "c2") or row["on_absorber_tuning"], row
            assert row["at_floor"] is False and row["not_converged_why"].startswith("still moving"), row
            continue
        assert row["within_limits"] is True and row["converged_s"] is not None
        assert row["force_n"] == pytest.approx(row["force_fd_n"], rel=0.01), row
        assert row["attenuation_db"] > 40.0     # line cancelled down to the 40 dB sensor-noise floor or below
        assert (row["voltage_v"] is not None) == (row["concept"] in ("c3", "c4"))


def test_rerun_from_the_report_scenario_is_identical(report, cli, tmp_path):
    out, _ = report
    again = tmp_path / "again"
    r = cli("compare", "--scenario", str(out / "scenario.toml"), "--mesh-hz", "300,800", "--duration-s", "0.6",
            "--out", str(again), "--json")
    assert r.returncode == 0, r.stderr
    a = json.loads((out / "summary.json").read_text())
    b = json.loads(r.stdout)
    assert a["rows"] == b["rows"] and a["verdicts"] == b["verdicts"]


@pytest.mark.parametrize("args, needle", [
    (("--mesh-hz", "0"), "--mesh-hz"),
    (("--mesh-hz", "300,abc"), "--mesh-hz"),
    (("--duration-s", "0.01"), "--duration-s"),
    (("--set", "rotor.bearing_k_n_per_m=-1"), "rotor.bearing_k_n_per_m"),
    (("--form", "iir"), "--form"),
])
def test_bad_input(cli, tmp_path, args, needle):
    r = cli("compare", *args, "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_atomic_dir_keeps_the_old_folder_on_failure(tmp_path):
    out = tmp_path / "rep"
    with atomic_dir(out) as d:
        (d / "a.txt").write_text("first")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as d:
            (d / "a.txt").write_text("half")
            raise RuntimeError("died midway")
    assert (out / "a.txt").read_text() == "first"
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]
    with atomic_dir(out) as d:
        (d / "a.txt").write_text("second")
        (d / "b.txt").write_text("new")
    # an existing folder gets each file replaced whole and keeps what else it holds
    (out / "mine.txt").write_text("user file")
    with atomic_dir(out) as d:
        (d / "b.txt").write_text("third")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt", "mine.txt"]
    assert (out / "a.txt").read_text() == "second" and (out / "b.txt").read_text() == "third"
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]


def test_python_dash_m_and_help(cli):
    from conftest import run_cli_subprocess

    r = run_cli_subprocess("--help")          # the real entry point once, in its own interpreter
    assert r.returncode == 0 and "usage: avc" in r.stdout and "compare" in r.stdout, r.stderr
    for cmd in ("compare", "concepts", "modes", "parametric", "fxlms", "noise", "absorber", "sweep", "bench"):
        r = cli(cmd, "--help")
        assert r.returncode == 0 and "usage: avc" in r.stdout, (cmd, r.stderr)
    assert "[Hz]" in cli("compare", "--help").stdout


def test_compare_runs_every_unit_once_in_order():
    """run_compare runs its cases one after the other in the caller's thread: the progress names the
    band study, every single concept at every mesh frequency in list order, then the absorber's units
    (two per mesh frequency: free and locked), and nothing runs on another thread."""
    import threading

    from avc.scenario import load_scenario
    from avc.studies.compare import run_compare
    from plant.rotor import CONCEPTS

    seen, threads = [], set()

    def progress(label):
        seen.append(label)
        threads.add(threading.current_thread().name)
    cmp = run_compare(load_scenario(), mesh_hz=(300.0,), duration_s=0.2, pairs=(), progress=progress)
    mesh = cmp.settings["mesh_hz"]
    assert len(mesh) == 2            # 300 Hz and the absorber's tuning point
    assert seen == (["frequency-domain study"] + [f"FxLMS {c} at {f:g} Hz" for c in CONCEPTS for f in mesh]
                    + ["absorber"] * 4)
    assert threads == {threading.main_thread().name}


def test_compare_report_is_the_report_of_the_finished_comparison(tmp_path):
    """compare_report (what avc compare runs) writes, byte for byte, what write_report makes from the
    Comparison it returns."""
    import filecmp

    from avc.report.compare import compare_report, write_report
    from avc.report.compare_plots import FIGURES
    from avc.scenario import load_scenario

    scn = load_scenario()
    cmp, files, command = compare_report(scn, tmp_path / "a", mesh_hz=(300.0,), duration_s=0.2)
    write_report(cmp, scn, tmp_path / "b", command)
    assert set(FIGURES) <= set(files) and "report.md" in files
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == files
    assert [f for f in files if not filecmp.cmp(tmp_path / "a" / f, tmp_path / "b" / f, shallow=False)] == []


def test_compare_report_leaves_nothing_when_the_study_fails(tmp_path, monkeypatch):
    """A failure in the study (here in the pairs) leaves no report folder and no staging folder."""
    import avc.studies.combine as combine
    from avc.errors import InputError
    from avc.report.compare import compare_report
    from avc.scenario import load_scenario

    def boom(*a, **k):
        raise InputError("pairs: refused for the test")
    monkeypatch.setattr(combine, "combine_study", boom)
    with pytest.raises(InputError, match="refused for the test"):
        compare_report(load_scenario(), tmp_path / "rep", mesh_hz=(300.0,), duration_s=0.2)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kw, cls, param", [
    (dict(mesh_hz=-1), TypeError, "mesh_hz"), (dict(mesh_hz=[-1.0]), ValueError, "mesh_hz"),
    (dict(mesh_hz=[]), ValueError, "mesh_hz"), (dict(duration_s="2"), TypeError, "duration_s"),
    (dict(duration_s=0.1), ValueError, "duration_s"), (dict(snr_err_db=float("nan")), ValueError, "snr_err_db"),
    (dict(seed=-1), ValueError, "seed"), (dict(seed=1.5), TypeError, "seed"), (dict(form="iir"), ValueError, "form"),
    (dict(absorber_target="bogus"), ValueError, "absorber_target"), (dict(pairs=("c3+c9",)), ValueError, "pairs"),
    (dict(pairs=("c4",)), ValueError, "pairs"), (dict(progress=5), TypeError, "progress"),
])
def test_library_compare_refuses_bad_arguments_before_any_work(kw, cls, param, monkeypatch):
    """avc.compare checks its arguments at the edge: an AvcError that is the built-in a user expects,
    naming the API parameter (not a CLI flag), raised before the first run."""
    import avc
    import avc.studies.compare as cmp_mod

    monkeypatch.setattr(cmp_mod, "_run_active", lambda *a, **k: pytest.fail("work started before the checks"))
    with pytest.raises(cls) as ei:
        avc.compare(avc.load_scenario(), **kw)
    assert isinstance(ei.value, avc.AvcError) and ei.value.parameter == param
    assert str(ei.value).startswith(param + ":") and "--" not in str(ei.value)
    with pytest.raises(TypeError) as ei:
        avc.compare("baseline")
    assert isinstance(ei.value, avc.AvcError) and ei.value.parameter == "scn"
