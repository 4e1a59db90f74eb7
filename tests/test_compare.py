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
            # against the bare rotor: the same uncontrolled level as the active concepts of the baseline plant
            c4 = next(r for r in js["rows"] if r["concept"] == "c4" and r["mesh_hz"] == row["mesh_hz"])
            # (on the lightly damped torsion mode the 0.6 s FxLMS run's start-up transient is not quite gone)
            tol = 0.01 if row["on_absorber_tuning"] else 1e-6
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


def test_absorber_thread_changes_nothing():
    """run_compare integrates the absorber on a second thread beside the FxLMS runs: its summary is
    identical, bit for bit, to the same run done one after the other (the two share no state, and both
    run on one BLAS thread), and the progress reports the same units."""
    from avc.scenario import load_scenario
    from avc.studies.compare import run_compare

    scn = load_scenario()
    seen = {True: [], False: []}
    out = {t: run_compare(scn, mesh_hz=(300.0,), duration_s=0.2, pairs=(), absorber_thread=t,
                          progress=seen[t].append).to_json() for t in (True, False)}
    assert out[True] == out[False]
    assert seen[True] == seen[False] and seen[True].count("absorber") == 4   # 300 Hz and the tuning point


def test_second_thread_shares_the_single_runs_and_changes_nothing(monkeypatch):
    """Once the absorber is done its thread takes single-concept runs from the end of their list: forced
    here (the absorber returns at once, and this thread's first run waits until that thread has finished
    one), the summary and the progress are, bit for bit, those of the runs done one after the other."""
    import threading

    import avc.studies.absorber_rotor as absorber_rotor
    import avc.studies.fxlms as fxlms
    from avc.scenario import load_scenario
    from avc.studies.compare import run_compare
    from plant.rotor import CONCEPTS

    scn = load_scenario()
    real = absorber_rotor.absorber_rotor_study
    ab = {}

    def absorber_at_once(scn, target, mesh_hz, progress=None, transient=True):
        key = (target, tuple(mesh_hz))
        if key not in ab:
            ab[key] = real(scn, target, mesh_hz, transient=transient)
        for _ in range(2 * len(mesh_hz)):
            progress()
        return ab[key]
    monkeypatch.setattr(absorber_rotor, "absorber_rotor_study", absorber_at_once)
    ran_on = {}
    second_did_one = threading.Event()
    case = fxlms.fxlms_case
    threaded = [False]

    def traced(scn, c, f, **k):
        main = threading.current_thread() is threading.main_thread()
        if main and not ran_on and threaded[0]:
            assert second_did_one.wait(120), "the second thread took no single run"
        out = case(scn, c, f, **k)
        ran_on[(c, f)] = "main" if main else threading.current_thread().name
        if not main:
            second_did_one.set()
        return out
    monkeypatch.setattr(fxlms, "fxlms_case", traced)
    seen = {True: [], False: []}
    out = {}
    for t in (False, True):
        ran_on.clear()
        threaded[0] = t
        out[t] = run_compare(scn, mesh_hz=(300.0,), duration_s=0.2, pairs=(), absorber_thread=t,
                             progress=seen[t].append).to_json()
    assert out[True] == out[False] and seen[True] == seen[False]
    second = [c for c, name in ran_on.items() if name.startswith("avc-absorber")]
    assert second and len(second) < len(ran_on) == 2 * len(CONCEPTS)   # both threads ran some of the runs
    assert "FxLMS c1_torque at 300 Hz" in seen[True] and seen[True].count("absorber") == 4


def test_on_singles_waits_for_the_second_thread(monkeypatch):
    """on_singles (where compare_report forks its plotting process) comes only once the second thread is
    done, here an absorber still integrating when the last single run ends: a fork then copies no
    thread in the middle of its work."""
    import threading
    import time

    import avc.studies.absorber_rotor as absorber_rotor
    import avc.studies.fxlms as fxlms
    from avc.scenario import load_scenario
    from avc.studies.compare import run_compare
    from plant.rotor import CONCEPTS

    real = absorber_rotor.absorber_rotor_study
    singles_done, absorber_done = threading.Event(), threading.Event()
    n_runs = []

    def late_absorber(*a, **k):
        out = real(*a, **k)
        assert singles_done.wait(120)
        time.sleep(0.3)             # (still at work when this thread reaches on_singles)
        absorber_done.set()
        return out
    case = fxlms.fxlms_case

    def counted(*a, **k):
        out = case(*a, **k)
        n_runs.append(1)
        if len(n_runs) == 2 * len(CONCEPTS):
            singles_done.set()
        return out
    monkeypatch.setattr(absorber_rotor, "absorber_rotor_study", late_absorber)
    monkeypatch.setattr(fxlms, "fxlms_case", counted)
    seen = []
    run_compare(load_scenario(), mesh_hz=(300.0,), duration_s=0.2, pairs=(),
                on_singles=lambda part: seen.append(absorber_done.is_set()))
    assert seen == [True]


def test_shared_runs_raise_the_first_failure_in_list_order():
    """_SharedRuns raises what the serial loop would raise, the failure of the first failed case,
    whichever thread met its failure first; a failure met from the list's start hands out no more cases.
    ``hold``: whose first case waits until the other thread has stopped working."""
    import threading

    from avc.studies.compare import _SharedRuns

    def run_shared(fail, hold):
        ran = []
        stopped = {"main": threading.Event(), "other": threading.Event()}
        first = {"main": True, "other": True}

        def run(k):
            me = "main" if threading.current_thread() is threading.main_thread() else "other"
            if me == hold and first[me]:
                first[me] = False
                assert stopped["other" if me == "main" else "main"].wait(60)
            ran.append(k)
            if k in fail:
                raise ValueError(f"case {k}")
            return k * k
        sr = _SharedRuns([(k,) for k in range(10)], run)

        def other():
            sr.work(from_end=True)
            stopped["other"].set()
        th = threading.Thread(target=other)
        th.start()
        sr.work()
        stopped["main"].set()
        try:
            return sr.results(), sorted(ran)
        except ValueError as e:
            return str(e), sorted(ran)
        finally:
            th.join()

    # this thread holds on its first case (0); the other one runs 9, 8, ... meanwhile
    assert run_shared(set(), "main") == ([k * k for k in range(10)], list(range(10)))
    # the other thread fails on 7 first; this one then runs 0-6 itself and meets 3, which is raised
    assert run_shared({3, 7}, "main") == ("case 3", [0, 1, 2, 3, 7, 8, 9])
    # only 7 fails: every case before it is run (here), and 7's failure is raised
    assert run_shared({7}, "main") == ("case 7", list(range(10)))
    # the other thread holds on its first case (9); this one fails on 0: nothing more is handed out
    assert run_shared({0}, "other") == ("case 0", [0, 9])
    assert run_shared({0, 9}, "other") == ("case 0", [0, 9])


def test_pipelined_report_is_the_report_of_the_finished_comparison(tmp_path):
    """compare_report (what avc compare runs) draws the convergence, spectra and force figures in a forked
    process from the partial Comparison handed over after the single concepts, while the pairs and the
    absorber go on: every file, byte for byte, is what write_report makes from the finished Comparison,
    and on_singles saw exactly the single concepts' rows and results."""
    import filecmp

    from avc.report.compare import compare_report, write_report
    from avc.report.compare_plots import EARLY
    from avc.scenario import load_scenario
    from avc.studies.compare import run_compare

    scn = load_scenario()
    cmp, files, command = compare_report(scn, tmp_path / "a", mesh_hz=(300.0,), duration_s=0.2)
    write_report(cmp, scn, tmp_path / "b", command)
    assert set(EARLY) <= set(files) and "report.md" in files
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == files
    assert [f for f in files if not filecmp.cmp(tmp_path / "a" / f, tmp_path / "b" / f, shallow=False)] == []
    seen = []
    full = run_compare(scn, mesh_hz=(300.0,), duration_s=0.2, on_singles=seen.append, absorber_thread=False)
    (part,) = seen
    singles = [r for r in full.rows if r["concept"] != "absorber"]
    assert part.rows == singles and set(part.results) == set(full.results) and not part.pairs
    assert part.settings == {k: full.settings[k] for k in ("mesh_hz", "fixed_mesh_hz")}


def test_pipelined_report_leaves_nothing_when_the_study_fails_after_the_fork(tmp_path, monkeypatch):
    """A failure after the plotting process started (here in the pairs) stops that process and leaves
    no report folder and no staging folder behind."""
    import avc.studies.combine as combine
    from avc.errors import InputError
    from avc.report.compare import compare_report
    from avc.scenario import load_scenario

    def boom(*a, **k):
        raise InputError("pairs: refused for the test")
    monkeypatch.setattr(combine, "combine_study", boom)
    import multiprocessing as mp

    with pytest.raises(InputError, match="refused for the test"):
        compare_report(load_scenario(), tmp_path / "rep", mesh_hz=(300.0,), duration_s=0.2)
    assert list(tmp_path.iterdir()) == []
    assert [p for p in mp.active_children() if p.name == "avc-plots"] == []     # stopped, not left drawing
