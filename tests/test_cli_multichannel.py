"""``avc fxlms --concept c3+c4``: the per-actuator text summary, --leak per actuator, --sensors."""
import json
import re

import pytest


def test_combination_text_summary_per_actuator(cli):
    r = cli("fxlms", "--concept", "c3+c4", "--duration-s", "1", "--snr-err-db", "inf")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    for c in ("c3", "c4"):
        assert re.search(rf"actuator {c} \(leak 0\)", out), out
    lines = [ln for ln in out.splitlines() if ln.strip().startswith("h1: force")]
    assert len(lines) == 2 and all(" V, I " in ln and " VA" in ln for ln in lines), lines
    # the totals line is the sum of the printed actuator forces (4 significant digits)
    forces = [float(re.search(r"force ([0-9.e+-]+) N", ln).group(1)) for ln in lines]
    tot = float(re.search(r"totals h1: sum \|F_j\| ([0-9.e+-]+) N", out).group(1))
    assert tot == pytest.approx(sum(forces), rel=2e-3)
    assert "eigenvalues of Shat^H S" in out


def test_leak_per_actuator_and_sensors_reach_the_json(cli):
    r = cli("fxlms", "--concept", "c3+c4", "--duration-s", "0.3", "--leak", "0,0.001",
            "--sensors", "housing,dvn4.uz", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert js["leaks"] == [0.0, 0.001] and [a["leak"] for a in js["actuators"]] == [0.0, 0.001]
    assert [s["sensor"] for s in js["sensors"]] == ["housing", "dvn4.uz"]


def test_single_concept_json_keeps_its_keys(cli):
    r = cli("fxlms", "--concept", "c4", "--duration-s", "0.3", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert not {"actuators", "totals", "leaks", "sensors", "model_eigs"} & set(js)
    assert {"force_n", "voltage_v", "current_a", "power_va", "leak", "attenuation_db"} <= set(js)
    assert isinstance(js["force_n"][0], float) and isinstance(js["leak"], float)


@pytest.mark.parametrize("args, needle", [
    (("--concept", "c3+c4", "--leak", "0,0.1,0.2"), "--leak"),
    (("--concept", "c4", "--leak", "0,0.1"), "--leak"),
    (("--concept", "c3+c4", "--leak", "0,-1"), "--leak"),
    (("--concept", "c3+c4", "--leak", "0,x"), "--leak"),
    (("--concept", "c4", "--leak", "1e30"), "--leak"),          # mu beta >= 1: the weights would flip sign
    (("--concept", "c3+c4", "--sensors", "dvn4.uz"), "--sensors"),
    (("--concept", "c3+c4", "--sensors", "housing,nosuch.uz"), "nosuch.uz"),
])
def test_bad_multichannel_input(cli, args, needle):
    r = cli("fxlms", *args, "--duration-s", "0.2")
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
