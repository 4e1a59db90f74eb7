"""The plant commands as a user runs them (conftest.run_cli): JSON shape, files, bad input -> one line, exit 2."""
import json

import numpy as np
import pytest


def test_modes_json(cli):
    r = cli("modes", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert js["n_dof"] == 75 and len(js["modes"]) == 75
    f = [m["f_hz"] for m in js["modes"]]
    assert f == sorted(f) and f[0] == 0.0 and js["modes"][0]["label"] == "rigid-body roll"
    # the corrected model's ROSS-verified modes (tests/test_rotor.py golden values), as the CLI prints them
    tors = [m["f_hz"] for m in js["modes"] if m["label"].startswith("torsion, gear pair")]
    assert tors[0] == pytest.approx(192.30, rel=1e-4)
    assert [m["f_hz"] for m in js["modes"][1:6]] == pytest.approx([25.35, 40.62, 192.30, 284.35, 317.60], rel=2e-4)
    assert [m["f_hz"] for m in js["modes"] if m["label"].startswith("mesh")][0] == pytest.approx(6927.0, rel=1e-4)
    r2 = cli("modes", "--json", "--concept2")
    assert json.loads(r2.stdout)["n_dof"] == 76


def test_concepts_json_and_out_folder(cli, tmp_path):
    out = tmp_path / "rep"
    r = cli("concepts", "--json", "--out", str(out), "--points", "181")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert len(js["f_hz"]) == 181 and js["f_hz"][0] == 100.0 and js["f_hz"][-1] == 1000.0
    assert set(js["concepts"]) == {"c1_torque", "c1_force", "c2", "c3", "c4"}
    for c, d in js["concepts"].items():
        assert len(d["force_n"]) == 181 and all(v > 0 for v in d["force_n"])
        assert ("voltage_v" in d) == (c in ("c3", "c4"))
    for c in ("c3", "c4"):
        assert {"current_a", "power_va"} <= set(js["concepts"][c])
    assert len(js["housing_accel_te_db"]) == 181 and set(js["si_db"]) == set(js["concepts"])
    # regression pin of THIS (corrected) model within 1 %, not a paper number: regenerate with
    # `python -m avc concepts --json --points 181` (measured 493.18 Hz; 493.16 Hz at the default 901 points)
    assert js["crosspoint_hz"] == pytest.approx(493.2, rel=0.01) and js["variant"] == "single"
    assert json.loads((out / "concepts.json").read_text()) == js
    csv_lines = (out / "concepts.csv").read_text().splitlines()
    assert len(csv_lines) == 182 and csv_lines[0].startswith("f_hz,")
    for name in ("fig08_mesh_force", "fig09_housing_response", "fig10_required_force", "fig11_piezo",
                 "fig13_sensitivity_index"):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "no temporary files left"


def test_concepts_is_deterministic_and_human_table(cli):
    a = cli("concepts", "--json", "--points", "91")
    b = cli("concepts", "--json", "--points", "91")
    assert a.stdout == b.stdout
    h = cli("concepts")
    assert h.returncode == 0 and "cross-point" in h.stdout and "c3 [N]" in h.stdout


def test_reaction_variant_reports_its_variant(cli):
    js = json.loads(cli("concepts", "--json", "--variant", "reaction", "--points", "91").stdout)
    assert js["variant"] == "reaction"
    assert js["crosspoint_hz"] is None and js["crosspoint_reason"]


def test_parametric_json(cli):
    r = cli("parametric", "--json")
    assert r.returncode == 0, r.stderr
    cases = json.loads(r.stdout)["cases"]
    assert [(c["shaft_diameter_mm"], c["bearing_stiffness_scale"]) for c in cases] == \
        [(9.52, 1.0), (6.35, 1.0), (12.7, 1.0), (9.52, 0.5), (9.52, 2.0)]
    cp = {c["shaft_diameter_mm"]: c["crosspoint_hz"] for c in cases if c["bearing_stiffness_scale"] == 1.0}
    assert cp[6.35] < cp[9.52] < cp[12.7]
    # the paper: bearing stiffness barely moves the cross-point (here within 2 %)
    base = cp[9.52]
    for c in cases:
        if c["bearing_stiffness_scale"] != 1.0:
            assert abs(c["crosspoint_hz"] / base - 1) < 0.02
    # each case pinned within 1 % to THIS (corrected) model's value, regression pins (model values, not
    # the paper's), regenerated with `python -m avc parametric --json`:
    pins = {(9.52, 1.0): 493.2, (6.35, 1.0): 248.4, (12.7, 1.0): 796.0, (9.52, 0.5): 496.7, (9.52, 2.0): 491.4}
    for c in cases:
        key = (c["shaft_diameter_mm"], c["bearing_stiffness_scale"])
        assert c["crosspoint_hz"] == pytest.approx(pins[key], rel=0.01), (key, c["crosspoint_hz"])
    # 1 % does not tell the bearing cases from the base case apart: pin their (small) shifts too, within
    # 20 % of the shift (measured +0.708 % for x0.5 and -0.348 % for x2; softer bearings raise it)
    shift = {c["bearing_stiffness_scale"]: c["crosspoint_hz"] / base - 1 for c in cases
             if c["shaft_diameter_mm"] == 9.52}
    assert shift[0.5] == pytest.approx(0.00708, rel=0.2) and shift[2.0] == pytest.approx(-0.00348, rel=0.2)


@pytest.mark.parametrize("args, needle", [
    (("concepts", "--set", "rotor.bearing_k_n_per_m=-2e7"), "rotor.bearing_k_n_per_m"),
    (("concepts", "--set", "rotor.mesh_k_n_per_m=nan"), "rotor.mesh_k_n_per_m"),
    (("concepts", "--set", "rotor.not_a_key=1"), "rotor.not_a_key"),
    (("concepts", "--concepts", "c1_torque,c7"), "c7"),
    (("concepts", "--variant", "diagonal"), "diagonal"),
    (("concepts", "--f-min-hz", "800", "--f-max-hz", "300"), "empty band"),
    (("concepts", "--f-min-hz", "nan"), "--f-min-hz"),
    (("concepts", "--points", "1"), "--points"),
    (("modes", "--scenario", "/nonexistent/s.toml"), "not found"),
    (("parametric", "--variant", "x"), "variant"),
    (("concepts", "--points", "many"), "--points"),
])
def test_bad_input_one_line_exit_2(cli, args, needle, tmp_path):
    r = cli(*args, "--out", str(tmp_path / "o")) if args[0] == "concepts" else cli(*args)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert needle in lines[0] and "Traceback" not in r.stderr
    assert r.stdout == ""
    assert not (tmp_path / "o").exists(), "a failed run writes nothing"
