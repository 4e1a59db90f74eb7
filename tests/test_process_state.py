"""avc leaves its caller's process as it found it (issue 21).

After the main study and every figure the library draws, the matplotlib backend, the garbage
collector's state and frozen count, the live threads and the child processes are what they were
before; the command-line entry returns its status instead of ending the process, so a caller's
``finally`` runs and ``python -m cProfile`` writes its profile.
"""
import gc
import multiprocessing
import pstats
import subprocess
import sys
import threading

import pytest


def _backend_setting():
    """The backend rcParam as stored, without resolving it (``matplotlib.get_backend()`` may itself
    pick and switch a backend when none has been chosen yet)."""
    import matplotlib

    return dict.__getitem__(matplotlib.rcParams, "backend")


def _state():
    return {"backend": _backend_setting(), "pyplot_imported": "matplotlib.pyplot" in sys.modules,
            "gc_enabled": gc.isenabled(), "gc_frozen": gc.get_freeze_count(),
            "threads": {t.ident for t in threading.enumerate()},
            "children": {p.pid for p in multiprocessing.active_children()}}


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_compare_and_every_figure_leave_the_process_alone(tmp_path):
    import avc
    from avc.report.compare import compare_report
    from avc.report.fxlms import write_fxlms_report, write_noise_report
    from avc.report.plots import combine_plot, parametric_plot, study_plots
    from avc.studies.combine import combine_study
    from avc.studies.frequency import concept_study

    scn = avc.load_scenario()
    before = _state()
    cmp, files, _ = compare_report(scn, tmp_path / "cmp", mesh_hz=(300.0,), duration_s=0.2)
    assert {"convergence.png", "absorber_vs_active.png", "summary.json"} <= set(files)
    assert set(avc.compare(scn, mesh_hz=(300.0,), duration_s=0.2, pairs=()).to_dict()) >= {"rows", "verdicts"}
    js, r = avc.fxlms_case(scn, "c4", 300.0, duration_s=0.2, keep_result=True)
    write_fxlms_report(tmp_path / "fx", js, r)
    write_noise_report(tmp_path / "nz", avc.noise_sweep(scn, "c4", 300.0, (20.0,), duration_s=0.2, seeds=1))
    study = concept_study(scn)
    (tmp_path / "band").mkdir()
    assert len(study_plots(study, tmp_path / "band", scn.piezo)) >= 4
    rows = [{"shaft_diameter_mm": 40.0, "bearing_stiffness_scale": 1.0, "_study": study}]
    parametric_plot(rows, tmp_path / "band")
    combine_plot(combine_study(scn, "c3+c4", "force"), tmp_path / "band" / "combine.png")
    assert _state() == before


def test_absorber_figures_leave_the_process_alone(tmp_path, cli):
    before = _state()
    for args in (("absorber", "slowflow", "--out", str(tmp_path / "sf")),
                 ("absorber", "simulate", "--case", "transient", "--t-end", "0.05", "--out", str(tmp_path / "sim"))):
        r = cli(*args)
        assert r.returncode == 0, r.stderr
    assert list((tmp_path / "sf").glob("*.png")) and list((tmp_path / "sim").glob("*.png"))
    assert _state() == before


def test_cli_entry_returns_its_status_and_the_callers_finally_runs(tmp_path):
    """main() returns; the code after it and the caller's finally run, and the exit status is the one
    the caller chose from it."""
    code = ("import sys\n"
            "from avc.cli import main\n"
            "try:\n"
            "    rc = main(['modes', '--json'])\n"
            "    print('after main', rc, file=sys.stderr)\n"
            "    bad = main(['fxlms', '--concept', 'c9'])\n"
            "    print('after bad', bad, file=sys.stderr)\n"
            "finally:\n"
            "    print('finally ran', file=sys.stderr)\n"
            "sys.exit(rc + 7)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 7, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines[0] == "after main 0" and lines[-2:] == ["after bad 2", "finally ran"], out.stderr
    assert out.stdout.lstrip().startswith("{")


def test_cprofile_writes_a_profile_of_the_command(tmp_path):
    prof = tmp_path / "prof"
    out = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m", "avc", "modes"],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    stats = pstats.Stats(str(prof))
    assert stats.total_calls > 1000
    assert any(fn.endswith("cli/__init__.py") and name == "main" for (fn, _, name) in stats.stats)


def test_no_process_wide_tricks_in_the_library():
    """No library module ends the process, freezes the collector, picks the global matplotlib backend
    or imports pyplot (the sweep's worker processes are its own, and may end themselves)."""
    import pathlib

    root = pathlib.Path(__file__).resolve().parent.parent
    found = []
    for pkg in ("avc", "plant", "controllers"):
        for path in (root / pkg).rglob("*.py"):
            text = path.read_text()
            for bad in ("os._exit(", "gc.freeze(", "matplotlib.use(", "import matplotlib.pyplot", "get_context(\"fork\")"):
                if bad in text and not (bad == "os._exit(" and path.parent.name == "sweep"):
                    found.append(f"{path.relative_to(root)}: {bad}")
    assert found == []
