"""``avc compare``'s pairs (c3+c4, c1_force+c4): rows against the frequency-domain min-norm forces and
the one-sensor bound sum_j |F_j| >= min_j |y|/|H_j| (combine.py), and verdicts that say so in dB."""
import math
import re

import pytest

from avc.scenario import load_scenario
from avc.studies.compare import PAIRS, SHORT, run_compare


@pytest.fixture(scope="module")
def cmp():
    return run_compare(load_scenario(), mesh_hz=(300.0, 500.0), duration_s=0.6)


def test_pair_rows_and_the_frequency_domain(cmp):
    mesh = cmp.settings["mesh_hz"]
    assert {(p["concept"], p["mesh_hz"]) for p in cmp.pairs} == {(c, f) for c in PAIRS for f in mesh}
    for p in cmp.pairs:
        acts = p["actuators"]
        assert [a["concept"] for a in acts] == p["concept"].split("+")
        assert p["force_n"] == pytest.approx(sum(a["force_n"] for a in acts), rel=1e-12)
        assert p["force_fd_n"] == pytest.approx(sum(a["force_fd_n"] for a in acts), rel=1e-12)
        stacks = [a for a in acts if a["power_fd_va"] is not None]
        assert p["power_fd_va"] == pytest.approx(sum(a["power_fd_va"] for a in stacks), rel=1e-12)
        assert p["power_va"] == pytest.approx(sum(a["power_va"] for a in stacks), rel=1e-12)
        if p["mesh_hz"] in (300.0, 500.0):
            assert p["converged"], p
            # the converged split is the min-norm one: each force within 1 % of the frequency domain
            for a in acts:
                assert a["force_n"] == pytest.approx(a["force_fd_n"], rel=0.01), (p["concept"], a)
            # one sensor: the pair's force sum is never below its best member alone (frequency domain,
            # exact) nor, within the 1 % of the loop, below the best single time-domain run
            members = [r for r in cmp.rows if r["mesh_hz"] == p["mesh_hz"] and r["concept"] in p["concept"].split("+")]
            assert p["force_fd_n"] >= min(r["force_fd_n"] for r in members) * (1 - 1e-9)
            assert p["force_n"] >= 0.99 * min(r["force_n"] for r in members)


def test_pair_verdicts_state_the_db(cmp):
    singles = [r for r in cmp.rows if r["concept"] != "absorber" and r["within_limits"] and r["converged"]]
    for p in cmp.pairs:
        v = [s for s in cmp.pair_verdicts if s.startswith(f"{SHORT[p['concept']]} pair at {p['mesh_hz']:.4g} Hz")]
        assert len(v) == 1, v
        if not p["converged"]:
            assert "not counted" in v[0]
            continue
        here = [r for r in singles if r["mesh_hz"] == p["mesh_hz"]]
        lo = min(here, key=lambda r: r["force_n"])
        d = 20 * math.log10(p["force_n"] / lo["force_n"])
        m = re.search(r"force sum [^;]*?, ([+-][0-9.]+) dB against the best single concept (.+?) \(", v[0])
        assert m and float(m.group(1)) == pytest.approx(d, abs=0.051) and m.group(2) == SHORT[lo["concept"]]
        assert ("beats it" in v[0].split(";")[0]) == (d < -0.01)
        pw = min((r for r in here if r["power_va"] is not None), key=lambda r: r["power_va"])
        dp = 10 * math.log10(p["power_va"] / pw["power_va"])
        m = re.search(r"piezo power [^;]*?, ([+-][0-9.]+) dB against the best single stack", v[0])
        assert m and float(m.group(1)) == pytest.approx(dp, abs=0.051)
