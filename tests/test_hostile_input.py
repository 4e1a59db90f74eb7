"""Inputs a hostile new user tries (issue 21, "The inputs that still crash, hang or pass as nonsense"):
numbers at the edge of floating point, outputs that cannot be written, scenario files nested beyond
the TOML parser's recursion, zero speeds of the absorber. Each is refused before any work: exit 2,
one line on stderr naming the flag, key or path, no traceback and no numpy RuntimeWarning."""
import errno
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import avc.errors as avc_errors

from avc.cli.validate import CASE_FLAGS, FLAG_RANGES
from avc.errors import InputError, ScenarioError
from avc.scenario import load_absorber_scenario, load_scenario

HUGE_INT = str(2**64)                       # 18446744073709551616: wraps to 0 in a uint64
EDGE = ("1e308", "-1e308", "1e-300", "nan", "inf", "-inf", "-0.0", HUGE_INT, "1e400")

FX = ("fxlms", "--concept", "c3", "--duration-s", "0.05")
NOISE = ("noise", "--concept", "c3", "--duration-s", "0.05", "--seeds", "1")
# flag -> the edge values it legitimately takes (the others must be refused)
ALLOWED = {
    "--mesh-hz": (), "--mesh-hz-end": (), "--harmonics": (), "--duration-s": (),
    "--seed": ("-0.0",), "--taps": (),
    "--mu": ("1e-300", HUGE_INT),             # 2**64 is in range, and refused by the stability check "--leak": ("1e-300", "-0.0"),
    "--model-phase-error-deg": ("1e-300", "-0.0"),
    "--snr-ref-db": ("inf", "1e400", "-0.0", "1e-300"), "--snr-err-db": ("inf", "1e400", "-0.0", "1e-300"),
    "--force-limit-n": ("inf", "1e400"), "--voltage-limit": (),
}
INT_FLAGS = ("--harmonics", "--seed", "--taps")


def _edge_table():
    rows = []
    for flag, ok in ALLOWED.items():
        base = FX + (("--form", "fir") if flag == "--taps" else ())
        for v in EDGE:
            if v in ok or (flag in INT_FLAGS and v == "-0.0"):
                continue
            rows.append((base + (f"{flag}={v}",), flag))
    for flag in ("--mesh-hz", "--harmonics", "--seed", "--seeds", "--duration-s"):
        rows += [(NOISE + (f"{flag}={v}",), flag) for v in EDGE if not (flag == "--seed" and v == "-0.0")]
    rows += [(NOISE + ("--snrs-db", v), "--snrs-db") for v in EDGE if v not in ("-0.0", "1e-300")]
    rows += [(("compare", f"--{k}={v}"), f"--{k}") for k in ("duration-s", "snr-err-db", "seed", "mesh-hz")
             for v in ("1e308", "-1e308", "nan", HUGE_INT)]
    rows += [(("concepts", f"--{k}={v}"), f"--{k}") for k in ("f-min-hz", "f-max-hz", "points")
             for v in ("1e308", "1e-300", "nan", "-0.0", HUGE_INT)]
    rows += [(("modes", f"--max-hz={v}"), "--max-hz") for v in ("1e308", "-1e308", "nan", "inf", "-0.0", "1e400")]
    rows += [(("absorber", "slowflow", f"--{k}={v}"), f"--{k}") for k in ("sigma-min", "sigma-max", "sigma-step")
             for v in ("1e308", "-1e308", "nan", "inf")]
    rows += [(("absorber", "simulate", "--case", "fig5", f"--t-end={v}"), "--t-end")
             for v in ("1e308", "nan", "inf", "-0.0", "1e-300", HUGE_INT)]
    rows += [(("absorber", "rotor", "--mesh-hz", v), "--mesh-hz") for v in ("1e308", "1e-300,300", HUGE_INT)]
    rows += [(("sweep", "x.toml", f"--workers={v}"), "--workers") for v in ("0", HUGE_INT)]
    return rows


def _one_line_refusal(r, needle):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.args, r.returncode, r.stderr[-1500:])
    assert len(lines) == 1, (r.args, r.stderr[-1500:])
    assert needle in lines[0], (r.args, lines[0])
    assert "Traceback" not in r.stderr and "Warning" not in r.stderr, r.stderr[-1500:]
    return lines[0]


@pytest.mark.parametrize("args,flag", _edge_table())
def test_edge_numbers_are_refused_in_one_line_naming_the_flag(cli, args, flag):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = cli(*args)
    _one_line_refusal(r, flag)
    assert not caught, [str(w.message) for w in caught]
    assert r.stdout == ""


def test_every_numeric_flag_of_every_command_has_a_range():
    """Every option of every sub-command parsed as a number (type=int/float or one of the CLI's
    number parsers) is in CASE_FLAGS or FLAG_RANGES, so check_args bounds it before any work."""
    from avc.cli import build_parser

    def actions(parser):
        for a in parser._actions:
            if hasattr(a, "choices") and isinstance(a.choices, dict):
                for sub in a.choices.values():
                    yield from actions(sub)
            elif a.type is not None and a.dest not in ("help", "version"):
                yield a
    numeric = {a.dest for a in actions(build_parser())}
    assert numeric, "no numeric option found: the walk over the parser is broken"
    assert numeric <= set(CASE_FLAGS) | set(FLAG_RANGES), numeric - set(CASE_FLAGS) - set(FLAG_RANGES)


@pytest.mark.parametrize("args", [
    FX + ("--snr-err-db", "1e308"), FX + ("--leak", "1e308"), FX + ("--mesh-hz", "1e308"),
    ("absorber", "rotor", "--mesh-hz", "1e308"),
])
def test_no_runtime_warning_reaches_the_terminal(args):
    """In a real process (numpy's warnings print to stderr there): one line, no 'Warning'."""
    r = subprocess.run([sys.executable, "-m", "avc", *args], capture_output=True, text=True, timeout=600)
    _one_line_refusal(r, args[-2])


def test_flag_messages_give_the_range(cli):
    """The flags' range checks name the parameter (main turns it into the flag, as for the library's)."""
    from argparse import Namespace

    from avc.cli.validate import check_number_flags

    with pytest.raises(InputError, match=r"^seed: 18446744073709551616 is out of range; allowed \[0, 4294967295\]"):
        check_number_flags(Namespace(seed=2**64))
    with pytest.raises(InputError, match=r"^model_phase_error_deg: 720.0 is out of range; allowed \[-180, 180\]") as e:
        check_number_flags(Namespace(model_phase_error_deg=720.0))
    assert e.value.parameter == "model_phase_error_deg"
    with pytest.raises(InputError, match=r"^force_limit_n: 1e-300 is out of range; allowed inf \(off\) or"):
        check_number_flags(Namespace(force_limit_n=1e-300))
    with pytest.raises(InputError, match=r"^leak: 1e\+308 is out of range"):
        check_number_flags(Namespace(leak=[0.0, 1e308]))
    r = cli("fxlms", "--concept", "c4", "--model-phase-error-deg", "720")
    assert r.returncode == 2 and r.stderr == ("avc fxlms: error: --model-phase-error-deg: 720.0 is out of range; "
                                              "allowed [-180, 180]\n")
    check_number_flags(Namespace(force_limit_n=float("inf"), leak=[0.0, 0.1], seed=2**32 - 1, points=901))


# ------------------------------------------------------------------------------------------------
# scenario keys
# ------------------------------------------------------------------------------------------------
def test_an_integer_key_refuses_a_float():
    """points = 901.0 was read as 901; it is refused with the key's range (TOML and --set alike)."""
    with pytest.raises(ScenarioError, match=r"study.points: expected a whole number \(no decimal point\) in "
                                            r"\[2, 200001\], got 901.0"):
        load_scenario(overrides=["study.points=901.0"])
    assert load_scenario(overrides=["study.points=901"]).study.points == 901


@pytest.mark.parametrize("value", [str(10**400), str(-10**400)])
def test_a_float_key_refuses_an_integer_beyond_the_float_range(value):
    with pytest.raises(ScenarioError, match=r"rotor.gear_mass_kg: an integer of 401 digits is out of range; "
                                            r"allowed \[0.01, 50\] kg"):
        load_scenario(overrides=[f"rotor.gear_mass_kg={value}"])


@pytest.mark.parametrize("key", ["operation.pinion_speed_rad_s", "operation.mesh_freq_rad_s"])
@pytest.mark.parametrize("value", ["0", "0.0", "-1", "-0.0", "1e-300", "-800"])
def test_the_absorber_refuses_zero_and_negative_speeds(key, value):
    """A standing gear divided by zero (the absorber's Q term is m r Omega^2)."""
    with pytest.raises(ScenarioError, match=rf"{key}: .* is out of range; allowed \[1, "):
        load_absorber_scenario(overrides=[f"{key}={value}"])


def test_the_absorber_at_its_lowest_speed_runs(cli):
    """1 rad/s, the range's end, gives finite constants: P and Q are both proportional to the gear
    speed (mu_hat = Omega_g/(omega1 eps)), so kappa = sqrt(P Q) is 1/800 of the 800 rad/s baseline's
    and v = P/Q is the same."""
    import json

    base = json.loads(cli("absorber", "params", "--json").stdout)
    r = cli("absorber", "params", "--json", "--set", "operation.pinion_speed_rad_s=1")
    assert r.returncode == 0, r.stderr
    slow = json.loads(r.stdout)
    assert slow["kappa"] == pytest.approx(base["kappa"] / 800.0, rel=1e-9)
    assert slow["v"] == pytest.approx(base["v"], rel=1e-12)


def test_zero_speed_through_the_cli_is_one_line(cli):
    _one_line_refusal(cli("absorber", "params", "--set", "operation.pinion_speed_rad_s=0"),
                      "operation.pinion_speed_rad_s")


@pytest.mark.parametrize("body", [
    "[rotor]\ngear_mass_kg = " + "[" * 5000 + "]" * 5000 + "\n",
    "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
])
def test_a_scenario_nested_beyond_the_parsers_recursion_is_one_line(cli, tmp_path, body):
    f = tmp_path / "deep.toml"
    f.write_text(body)
    for args in (("modes", "--scenario", f), ("absorber", "params", "--scenario", f)):
        line = _one_line_refusal(cli(*args), str(f))
        assert "nested too deeply" in line
    spec = tmp_path / "spec.toml"
    spec.write_text('[sweep]\nname = "d"\nkind = "fxlms"\n' + body)
    assert "nested too deeply" in _one_line_refusal(cli("sweep", spec, "--out", tmp_path / "o"), str(spec))
    assert not (tmp_path / "o").exists()
    deep = "[" * 3000 + "]" * 3000
    assert "nested too deeply" in _one_line_refusal(cli("modes", "--set", f"rotor.gear_mass_kg={deep}"),
                                                    "--set rotor.gear_mass_kg")


# ------------------------------------------------------------------------------------------------
# outputs that cannot be written
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args", [("modes", "--json"), ("modes",), ("modes", "--list-keys", "--json"),
                                  ("absorber", "params", "--json")])
def test_stdout_on_a_full_disk_is_one_line(args):
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "avc", *args], stdout=full, stderr=subprocess.PIPE, text=True,
                           timeout=600)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [f"avc {args[0]}: error: cannot write to standard output: "
                                             f"{os.strerror(errno.ENOSPC)}"]


def test_out_with_a_name_over_the_file_systems_limit(cli, tmp_path):
    name_max = os.pathconf(tmp_path, "PC_NAME_MAX")
    long_dir = tmp_path / ("a" * (name_max + 1)) / "x"
    line = _one_line_refusal(cli("concepts", "--points", "3", "--out", long_dir), str(long_dir))
    assert line.endswith(os.strerror(errno.ENAMETOOLONG))
    # a name the system takes but the atomic write's staging sibling (".NAME.xxxxxxxx") would not
    near = tmp_path / ("b" * (name_max - 5))
    assert "the atomic write adds a prefix" in _one_line_refusal(cli("concepts", "--points", "3", "--out", near),
                                                                 str(near))
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("where", ["/proc/avc-hostile-out", "/sys/avc-hostile-out", "file/sub", "file"])
def test_out_the_user_may_not_write(cli, tmp_path, where):
    """/proc and /sys take no new folder even for root; a file in the way; nothing is computed."""
    (tmp_path / "file").write_text("mine")
    out = where if where.startswith("/") else str(tmp_path / where)
    if where.startswith("/sys") and os.access("/sys", os.W_OK) and not os.path.ismount("/sys"):
        pytest.skip("/sys is writable here")
    _one_line_refusal(cli("concepts", "--points", "3", "--out", out), out)
    assert (tmp_path / "file").read_text() == "mine"


def test_out_without_permission_names_the_folder(cli, tmp_path, monkeypatch):
    """As root no folder is read-only, so the system's refusal is simulated at the probe."""
    import avc.cli.validate as v

    def denied(*a, dir=None, **k):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dir))
    monkeypatch.setattr(v.tempfile, "mkdtemp", denied)
    out = tmp_path / "new"
    line = _one_line_refusal(cli("concepts", "--points", "3", "--out", out), str(out))
    assert line.endswith(f"cannot write in {tmp_path} (Permission denied)")


def test_a_disk_full_while_writing_leaves_nothing_half_written(cli, tmp_path, monkeypatch):
    """The check passed, then the disk fills at the third file: exit 2, one line naming that file, no
    --out folder, no staging folder, no temporary file."""
    import avc.io

    real = os.fsync
    calls = []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)
    monkeypatch.setattr(avc.io.os, "fsync", fsync)
    out = tmp_path / "rep"
    line = _one_line_refusal(cli("concepts", "--points", "3", "--out", out), str(out))
    assert line.endswith(os.strerror(errno.ENOSPC)) and len(calls) == 3
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------------------------------------
# silently ignored or silently wrapped
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("args,needle", [
    (FX + ("--taps", "8"), "--taps: the narrowband form has no taps"),
    (NOISE + ("--taps", "8"), "--taps: the narrowband form has no taps"),
    (NOISE + ("--harmonics", "2"), "--harmonics: the noise study measures the controlled line, harmonic 1"),
    (NOISE + ("--harmonics", "1"), "--harmonics: the noise study measures the controlled line, harmonic 1"),
    (FX + ("--model-phase-error-deg", "720"), "allowed [-180, 180]"),
    (FX + ("--seed", HUGE_INT), "allowed [0, 4294967295]"),
    (FX + ("--force-limit-n", "1e-300"), "allowed inf (off) or [0.001, 1e+09]"),
    (FX + ("--voltage-limit", "1e-300"), "allowed [0.01, 10000] V"),
    (("sweep", "x.toml", "--dask", ""), "--dask: give the scheduler's address"),
    (("sweep", "x.toml", "--dask", "  "), "--dask: give the scheduler's address"),
    (("concepts", "--set", "study.points=901.0"), "study.points: expected a whole number"),
    (FX + ("--set", "time.truncate_above_hz=200"), "time.truncate_above_hz: 200 Hz is not above the mesh frequency"),
    (FX + ("--mesh-hz", "300", "--mesh-hz-end", "600", "--set", "time.truncate_above_hz=500"),
     "time.truncate_above_hz: 500 Hz is not above the run-up's highest mesh frequency, 600 Hz"),
])
def test_what_was_ignored_or_wrapped_is_refused(cli, args, needle):
    assert needle in _one_line_refusal(cli(*args), needle.split(":")[0].split(" ")[0])


def test_taps_keep_their_meaning_in_the_fir_form(cli):
    import json

    r = cli(*FX, "--form", "fir", "--taps", "8", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["form"] == "fir"
    assert "--harmonics" not in cli("noise", "--help").stdout


def test_library_refuses_taps_with_the_narrowband_form(baseline):
    from avc.studies.fxlms import fxlms_case

    with pytest.raises(InputError, match=r"^taps: the narrowband form has no taps") as e:
        fxlms_case(baseline, "c3", 300.0, duration_s=0.05, taps=8)
    assert e.value.parameter == "taps"


def test_truncation_above_the_controlled_lines_runs_and_below_them_is_refused(baseline):
    """A cut at 2 x 300 Hz with harmonics 1..2 sits on the second line: refused; a cut above it runs
    and is what the run used (the harmonic check comes first, before any plant is built)."""
    import dataclasses

    from avc.studies.fxlms import fxlms_case

    te = dataclasses.replace(baseline.time, te_harmonics_m=(10e-6, 5e-6), te_phases_deg=(0.0, 0.0))
    for cut, ok in ((600.0, False), (650.0, True)):
        scn = dataclasses.replace(baseline, time=dataclasses.replace(te, truncate_above_hz=cut))
        if ok:
            js = fxlms_case(scn, "c3", 300.0, harmonics=2, duration_s=0.1)
            assert js["harmonics"] == [1, 2]
        else:
            with pytest.raises(InputError, match=r"^time.truncate_above_hz: 600 Hz is not above the highest "
                                                 r"controlled line \(harmonic 2\), 600 Hz") as e:
                fxlms_case(scn, "c3", 300.0, harmonics=2, duration_s=0.1)
            assert e.value.parameter == "time.truncate_above_hz"


@pytest.mark.parametrize("snrs", [(), [], np.array([]), "10", [float("nan")], [1e308], [10, None]])
def test_noise_sweep_refuses_an_empty_or_bad_snr_list(baseline, snrs):
    from avc.studies.fxlms import noise_sweep

    # (a str or a None among them is a wrong type: an InputTypeError, which is an AvcError too)
    with pytest.raises((InputError, avc_errors.InputTypeError), match=r"^snrs_db: ") as e:
        noise_sweep(baseline, "c3", snrs_db=snrs, duration_s=0.05, seeds=1)
    assert e.value.parameter == "snrs_db"


# ------------------------------------------------------------------------------------------------
# two runs writing the same --out
# ------------------------------------------------------------------------------------------------
HOLDER = """
import sys, time
from avc.io import out_lock
with out_lock(sys.argv[1]):
    print("locked", flush=True)
    sys.stdin.readline()            # hold the lock until the test says so (or kills us)
"""


def _holder(out):
    p = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_a_second_run_on_the_same_out_refuses_with_the_first_ones_pid(tmp_path):
    out = tmp_path / "rep"
    first = _holder(out)
    try:
        r = subprocess.run([sys.executable, "-m", "avc", "concepts", "--points", "3", "--out", str(out)],
                           capture_output=True, text=True, timeout=600)
        line = _one_line_refusal(r, f"--out {out}: another avc run (process {first.pid}) is writing this folder")
        assert str(tmp_path / ".rep.lock") in line
        assert not out.exists()                       # the second run wrote nothing
    finally:
        first.communicate("\n", timeout=60)
    assert first.returncode == 0
    assert not (tmp_path / ".rep.lock").exists()      # released on leaving
    r = subprocess.run([sys.executable, "-m", "avc", "concepts", "--points", "3", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (out / "concepts.json").is_file() and not (tmp_path / ".rep.lock").exists()


def test_the_lock_of_a_run_that_died_is_taken_over(tmp_path, cli):
    out = tmp_path / "rep"
    dead = _holder(out)
    dead.kill()
    dead.wait(timeout=60)
    lock = tmp_path / ".rep.lock"
    assert lock.read_text().strip() == str(dead.pid)    # left behind by the killed run
    r = cli("concepts", "--points", "3", "--out", out)
    assert r.returncode == 0, r.stderr
    assert (out / "concepts.json").is_file() and not lock.exists()


def test_out_lock_in_one_process_refuses_a_second_holder(tmp_path):
    """Two locks on one folder in one process (two open files: flock is per open file)."""
    from avc.io import out_lock

    with out_lock(tmp_path / "x"):
        with pytest.raises(InputError, match=rf"another avc run \(process {os.getpid()}\)"):
            with out_lock(tmp_path / "x"):
                pass
        with out_lock(tmp_path / "y"):                # another folder: its own lock
            assert sorted(p.name for p in tmp_path.iterdir()) == [".x.lock", ".y.lock"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("line,needle", [
    ("leak = 18446744073709551616", "leak: the integer 18446744073709551616 is too large to keep exactly"),
    ("mu_fraction = 1e-300", "mu_fraction: 1e-300 is out of range; allowed [1e-06, 1]"),
    ("harmonics = 2.0", "harmonics: expected a whole number, got 2.0"),
    ('"study.points" = 901.0', "study.points: expected a whole number (no decimal point)"),
])
def test_sweep_spec_edge_values_are_refused_before_any_case(cli, tmp_path, line, needle):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nname = "e"\nkind = "fxlms"\n[grid]\nmesh_hz = [300.0]\n[fixed]\nconcept = "c4"\n'
                    f'duration_s = 0.05\n{line}\n')
    assert needle in _one_line_refusal(cli("sweep", spec, "--out", tmp_path / "o"), needle.split(":")[0])
    assert not (tmp_path / "o").exists()


def test_without_flock_the_pid_decides(tmp_path, monkeypatch):
    """A file system without flock: a lock file naming a live process refuses, one naming a process
    that is gone (a pid past the system's limit) is taken over."""
    import fcntl

    from avc.io import out_lock

    def no_flock(fd, op):
        raise OSError(errno.ENOLCK, os.strerror(errno.ENOLCK))
    monkeypatch.setattr(fcntl, "flock", no_flock)
    lock = tmp_path / ".x.lock"
    lock.write_text(f"{os.getpid()}\n")
    with pytest.raises(InputError, match=rf"another avc run \(process {os.getpid()}\)"):
        with out_lock(tmp_path / "x"):
            pass
    gone = int(Path("/proc/sys/kernel/pid_max").read_text()) + 1
    lock.write_text(f"{gone}\n")
    with out_lock(tmp_path / "x"):
        assert lock.read_text().strip() == str(os.getpid())
    assert not lock.exists()


def _numeric_keys():
    from avc.schema import ABSORBER_SCHEMA, ROTOR_SCHEMA

    return [(kind, f"{s}.{k}", spec) for kind, schema in (("rotor", ROTOR_SCHEMA), ("absorber", ABSORBER_SCHEMA))
            for s, sec in schema.items() for k, spec in sec.items() if spec.numeric]


def test_every_numeric_scenario_key_has_a_finite_range():
    import math

    keys = _numeric_keys()
    assert len(keys) > 60
    open_ended = [k for _, k, spec in keys if not (math.isfinite(spec.lower) and math.isfinite(spec.upper))]
    assert open_ended == []


@pytest.mark.parametrize("kind,key", [(kind, key) for kind, key, _ in _numeric_keys()])
def test_every_numeric_scenario_key_refuses_the_edges_of_floating_point(kind, key):
    load = load_scenario if kind == "rotor" else load_absorber_scenario
    spec = dict((k, s) for _, k, s in _numeric_keys())[key]
    values = ["1e308", "-1e308", "nan", "inf", "-inf", "1e400", str(10**400)]
    if spec.kind == "floats":
        values = [f"[{v}]" for v in values]
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # a RuntimeWarning would fail the test
        for v in values:
            with pytest.raises(ScenarioError, match=rf"^{key}(\[0\])?: "):
                load(overrides=[f"{key}={v}"])


@pytest.mark.parametrize("kw,parameter", [
    (dict(snr_err_db=1e308), "snr_err_db"), (dict(snr_ref_db=-1e308), "snr_ref_db"), (dict(leak=1e308), "leak"),
    (dict(leak=[0.0, 1e308]), "leak"), (dict(mesh_hz=1e308), "mesh_hz"), (dict(mesh_hz=1e-300), "mesh_hz"),
    (dict(model_phase_error_deg=720.0), "model_phase_error_deg"), (dict(mu=float("nan")), "mu"),
    (dict(snr_ref_db=10**400), "snr_ref_db"), (dict(duration_s=float("inf")), "duration_s"),
])
def test_the_library_run_checks_its_numbers_first(baseline, kw, parameter):
    """fxlms_case itself (no CLI in front): an InputError naming the parameter, no OverflowError and
    no RuntimeWarning."""
    from avc.studies.fxlms import fxlms_case

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match=rf"^{parameter}: ") as e:
            fxlms_case(baseline, "c3", **{"duration_s": 0.05, **kw})
    assert e.value.parameter == parameter


def test_the_absorber_studies_check_their_numbers_first():
    from avc.studies.absorber import sigma_grid, simulate_case

    scn = load_absorber_scenario()
    for t in (1e308, 1e9):
        with pytest.raises(ScenarioError, match=r"^t_end_s: .* is out of range; allowed \[0.001, 100\] s"):
            simulate_case(scn, "fig5", t_end_s=t)
    with pytest.raises(InputError, match=r"^sigma_max: must lie in \[-10, 10\], got 1e\+308"):
        sigma_grid(-0.4, 1e308, 0.05)
    with pytest.raises(InputError, match=r"^sigma_step: too many sigma points \(7.5e\+299\)"):
        sigma_grid(-0.4, 0.35, 1e-300)
    assert sigma_grid(-0.4, 0.35, 0.05).tolist() == pytest.approx([-0.4 + 0.05 * i for i in range(16)], abs=1e-12)


def test_a_sweep_into_its_default_folder_is_locked_too(tmp_path, monkeypatch):
    """Without --out the sweep writes sweep-NAME/ in the current folder: a second sweep of the same
    spec there refuses with the first one's pid."""
    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nname = "d"\nkind = "fxlms"\n[grid]\nmesh_hz = [300.0]\n[fixed]\nconcept = "c4"\n'
                    'duration_s = 0.05\n')
    first = _holder(tmp_path / "sweep-d")
    try:
        r = subprocess.run([sys.executable, "-m", "avc", "sweep", str(spec), "--quiet"], capture_output=True,
                           text=True, timeout=600, cwd=tmp_path)
        _one_line_refusal(r, f"another avc run (process {first.pid})")
        assert not (tmp_path / "sweep-d").exists()
    finally:
        first.communicate("\n", timeout=60)
