"""Bad input through the CLI: exit 2, exactly one line on stderr naming the flag or key, no traceback,
nothing written (issue 10, "Bad input" and "Output integrity")."""
import os

import pytest

SWEEP_SPEC = '[sweep]\nname = "t"\nkind = "fxlms"\n[grid]\nmesh_hz = [300.0]\n[fixed]\nconcept = "c4"\nduration_s = 0.05\n'
UNWRITABLE = "/proc/avc-bad-input-out"          # /proc takes no new folders, even for root


def refused(r, needle, absent=()):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert len(lines) == 1, r.stderr[-2000:]
    assert needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr and r.stdout == "", (r.stdout[-500:], r.stderr[-500:])
    for a in absent:
        assert a not in lines[0], lines[0]
    return lines[0]


C4 = ("fxlms", "--concept", "c4", "--duration-s", "0.05")
NOISE = ("noise", "--concept", "c4", "--duration-s", "0.05", "--seeds", "1")

CASES = [
    # negative seeds, every command that takes one
    (C4 + ("--seed", "-1"), "--seed"),
    (NOISE + ("--seed", "-3"), "--seed"),
    (("compare", "--seed", "-1"), "--seed"),
    # SNRs
    (C4 + ("--snr-err-db=-inf",), "--snr-err-db"),
    (C4 + ("--snr-ref-db=-inf",), "--snr-ref-db"),
    (C4 + ("--snr-ref-db=nan",), "--snr-ref-db"),
    (C4 + ("--snr-err-db=nan",), "--snr-err-db"),
    (("compare", "--snr-err-db=-inf"), "--snr-err-db"),
    (NOISE + ("--snrs-db", "nan"), "--snrs-db"),
    (NOISE + ("--snrs-db", "10,-inf"), "--snrs-db"),
    (NOISE + ("--snrs-db", ""), "--snrs-db"),
    (NOISE + ("--snrs-db", " , "), "--snrs-db"),
    # sizes that cannot fit (memory budget) and run lengths that would hang
    (("fxlms", "--concept", "c4", "--duration-s", "1e9"), "--duration-s"),
    (("fxlms", "--concept", "c4", "--duration-s", "1000", "--set", "time.fs_hz=2e5"), "time.fs_hz"),
    (("fxlms", "--concept", "c4", "--set", "time.fs_hz=1e12"), "time.fs_hz"),
    (("concepts", "--points", "100000000"), "--points"),
    (("concepts", "--points", "1e8"), "--points"),
    (C4 + ("--form", "fir", "--taps", "4097"), "--taps"),
    (NOISE + ("--form", "fir", "--taps", "0"), "--taps"),
    (C4 + ("--set", "time.delay_samples=1001"), "time.delay_samples"),
    # messages that must name the input
    (("fxlms", "--concept", "c4", "--duration-s", "5e-5"), "--duration-s"),
    (C4 + ("--set", "rotor.modal_damping=0"), "rotor.modal_damping"),
    # accepted nonsense, now refused
    (("modes", "--max-hz", "nan"), "--max-hz"),
    (("modes", "--max-hz", "-5"), "--max-hz"),
    (("bench", "--only", ","), "--only"),
    (("concepts", "--f-max-hz", "1e9"), "--f-max-hz"),
    # scenario values (the schema's ranges)
    (("modes", "--set", "excitation.te_amplitude_m=0"), "excitation.te_amplitude_m"),
    (("modes", "--set", "rotor.bearing_k_n_per_m=1e-300"), "rotor.bearing_k_n_per_m"),
    (("modes", "--set", "rotor.youngs_modulus_pa=1e300"), "rotor.youngs_modulus_pa"),
    (C4 + ("--set", "time.truncate_above_hz=10"), "time.truncate_above_hz"),
    (C4 + ("--set", "time.te_harmonics_m=[1e300]"), "time.te_harmonics_m"),
    (C4 + ("--set", "piezo.stiffness_n_per_m=1e-300"), "piezo.stiffness_n_per_m"),
]


@pytest.mark.parametrize("args,needle", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_refused_with_one_line(cli, tmp_path, args, needle):
    out = tmp_path / "o"
    has_out = args[0] in ("fxlms", "noise", "compare", "concepts")
    r = cli(*args, *(("--out", str(out)) if has_out else ()), timeout=120)
    refused(r, needle)
    assert not out.exists() and os.listdir(tmp_path) == []


def test_short_duration_names_the_flag_not_internal_arrays(cli):
    line = refused(cli("fxlms", "--concept", "c4", "--duration-s", "5e-5"), "--duration-s", ("force_n", "x_r_m"))
    assert "mesh period" in line
    # one mesh period (1/300 s) is enough: the run goes through
    r = cli("fxlms", "--concept", "c4", "--duration-s", "0.0034")
    assert r.returncode == 0, r.stderr[-1000:]


def test_noise_nan_names_snrs_db_not_snr_ref_db(cli):
    refused(cli(*NOISE, "--snrs-db", "nan"), "--snrs-db", ("snr_ref_db",))


def test_non_utf8_scenario_file(cli, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_bytes(b'name = "x\xff\xfe"\n')
    refused(cli("modes", "--scenario", str(f)), "--scenario")


@pytest.mark.parametrize("budget,needle", [("1", "AVC_MEMORY_BUDGET_MB"), ("abc", "AVC_MEMORY_BUDGET_MB"),
                                           ("-5", "AVC_MEMORY_BUDGET_MB")])
def test_memory_budget_is_configurable(cli, tmp_path, monkeypatch, budget, needle):
    """2 s at 20 kHz is 40000 samples x 256 B = 9.8 MB, above a 1 MB budget; 'abc' and -5 are refused."""
    monkeypatch.setenv("AVC_MEMORY_BUDGET_MB", budget)
    line = refused(cli("fxlms", "--concept", "c4", "--out", str(tmp_path / "o")), needle)
    if budget == "1":
        assert "--duration-s" in line and "9.766 MB" in line, line
    assert os.listdir(tmp_path) == []


OUT_COMMANDS = [
    C4,
    NOISE,
    ("concepts", "--points", "11"),
    ("concepts", "--combine", "c3+c4", "--points", "11"),
    ("parametric",),
    ("compare",),
    ("absorber", "slowflow"),
    ("absorber", "simulate", "--case", "fig5"),
    ("absorber", "rotor"),
    ("sweep", "SPEC"),
]


@pytest.mark.parametrize("args", OUT_COMMANDS, ids=[" ".join(a) for a in OUT_COMMANDS])
@pytest.mark.parametrize("where", ["existing-file", "under-a-file", "unwritable"])
def test_out_refused_before_any_computing(cli, tmp_path, args, where):
    spec = tmp_path / "spec.toml"
    spec.write_text(SWEEP_SPEC)
    args = tuple(str(spec) if a == "SPEC" else a for a in args)
    f = tmp_path / "taken"
    f.write_text("user data")
    out = {"existing-file": f, "under-a-file": f / "sub", "unwritable": UNWRITABLE}[where]
    refused(cli(*args, "--out", str(out), timeout=60), "--out")
    assert f.read_text() == "user data" and sorted(os.listdir(tmp_path)) == ["spec.toml", "taken"]


@pytest.mark.parametrize("address", ["nonsense", "tcp://127.0.0.1:1", "http://127.0.0.1:8786", "tcp://host:notaport"])
def test_bad_dask_address_exits_at_once(cli, tmp_path, address):
    """A malformed or refused address ends with one line (the subprocess timeout, 30 s, is below the
    60 s the old code hung)."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SWEEP_SPEC)
    refused(cli("sweep", str(spec), "--dask", address, "--out", str(tmp_path / "o"), timeout=30), "--dask")
    assert os.listdir(tmp_path) == ["spec.toml"]


def test_text_output_with_null_fields(monkeypatch, capsys):
    """The fxlms summary prints n/a for null per-harmonic figures (voltage, residual, floor) and a null
    bound, instead of crashing on a format of None."""
    import avc.cli.fxlms as fx
    from avc.cli import main

    real = fx.fxlms_case

    def with_nulls(*a, **k):
        js, r = real(*a, **k)
        js = dict(js, mu_max=None, residual_floor_db=[None], voltage_fd_v=[None], voltage_v=[None],
                  residual_db=[None], attenuation_db=[None], power_va=[None])
        return js, r

    monkeypatch.setattr(fx, "fxlms_case", with_nulls)
    assert main(["fxlms", "--concept", "c4", "--duration-s", "0.05"]) == 0
    text = capsys.readouterr().out
    assert "(no stable bound)" in text and "V n/a V" in text and "attenuation n/a dB" in text, text
    monkeypatch.setattr(fx, "fxlms_case", lambda *a, **k: (dict(with_nulls(*a, **k)[0], diverged=True,
                                                                 diverged_at_s=None), None))
    assert main(["fxlms", "--concept", "c4", "--duration-s", "0.05"]) == 0
    assert "diverged at t = n/a s" in capsys.readouterr().out


def test_extreme_legal_values_print(cli):
    for args in (("--set", "time.te_harmonics_m=[1e-3]"), ("--set", "time.te_harmonics_m=[1e-9]"),
                 ("--mu", "1e9", "--no-stability-check")):
        r = cli(*C4, *args)
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-1000:]
        assert "within limits" in r.stdout


def test_out_accepts_a_new_nested_folder_and_an_existing_one(cli, tmp_path):
    out = tmp_path / "a" / "b"
    r = cli("concepts", "--points", "11", "--out", str(out))
    assert r.returncode == 0, r.stderr[-1000:]
    first = sorted(os.listdir(out))
    assert "concepts.json" in first and "concepts.csv" in first
    (out / "mine.txt").write_text("kept")
    r = cli("concepts", "--points", "11", "--out", str(out))
    assert r.returncode == 0, r.stderr[-1000:]
    assert sorted(os.listdir(out)) == sorted(first + ["mine.txt"]) and os.listdir(out.parent) == ["b"]


def test_non_utf8_sweep_spec_is_one_line(cli, tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_bytes(b'[sweep]\nname = "caf\xe9"\n')
    r = cli("sweep", str(spec), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "UTF-8" in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()
