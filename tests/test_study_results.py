"""Every study returns a frozen result with ``to_json()``; what the command line prints is that result's
JSON (the CLI, run as conftest.run_cli runs it, is the reference), so the library and the CLI cannot drift apart."""
import dataclasses
import json

import numpy as np
import pytest

from avc.io import to_jsonable
from avc.scenario import load_absorber_scenario
from avc.studies.absorber import ParamsReport, params_report
from avc.studies.frequency import ConceptStudy, concept_study, study_json
from avc.studies.result import StudyResult


def test_study_result_is_a_read_only_mapping():
    r = StudyResult({"a": np.float64(1.5), "b": [np.int64(2), float("nan")], "_series": np.arange(3)})
    assert r["a"] == 1.5 and set(r) == {"a", "b", "_series"} and len(r) == 3 and r.get("zz") is None
    assert r.to_dict() == {"a": 1.5, "b": [2, None]}             # "_" keys left out, NaN -> None
    assert json.loads(r.to_json()) == r.to_dict()
    assert to_jsonable(r)["b"] == [2, None]                      # to_jsonable takes any mapping
    with pytest.raises(TypeError):
        r["a"] = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.data = {}


def test_concept_study_to_json_is_what_avc_concepts_prints(baseline, cli):
    study = concept_study(baseline, 100.0, 2000.0, 41)
    assert isinstance(study, ConceptStudy)
    js = json.loads(study.to_json())
    assert js == to_jsonable(study_json(study))
    p = cli("concepts", "--f-min-hz", "100", "--f-max-hz", "2000", "--points", "41", "--json")
    assert p.returncode == 0, p.stderr
    printed = json.loads(p.stdout)
    for extra in ("scenario", "summary", "housing_level"):      # what the CLI adds from the scenario
        printed.pop(extra)
    assert printed == js
    with pytest.raises(dataclasses.FrozenInstanceError):
        study.te_m = 1.0


def test_absorber_params_to_json_is_what_the_cli_prints(cli):
    rep = params_report(load_absorber_scenario(), "eq2")
    assert isinstance(rep, ParamsReport) and rep["model"] == "eq2"
    p = cli("absorber", "params", "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == json.loads(rep.to_json())


def test_comparison_is_frozen_and_its_json_is_its_summary(baseline):
    from avc.report.compare import summary_json
    from avc.studies.compare import Comparison, run_compare

    from avc.studies.frequency import study_on_grid

    cmp = run_compare(baseline, [300.0], duration_s=0.3, snr_err_db=40.0)
    assert isinstance(cmp, Comparison)
    js = json.loads(cmp.to_json())
    assert js == summary_json(cmp)
    # the numbers in it are the physics': the converged FxLMS force of c4 at 300 Hz is the force the
    # frequency-domain study needs to cancel the housing line (Eq. 13), within 1 % after 0.3 s; the
    # band's cross-point is the concept study's
    row = next(r for r in js["rows"] if r["concept"] == "c4" and r["mesh_hz"] == 300.0)
    f_fd = float(study_on_grid(baseline, [300.0], concepts=("c4",)).force_n("c4")[0])
    assert row["force_n"] == pytest.approx(f_fd, rel=0.01)
    assert cmp.band.crosspoint_hz == pytest.approx(concept_study(baseline).crosspoint_hz, abs=1e-9)
    assert [r["concept"] for r in js["rows"]].count("absorber") == len(cmp.settings["mesh_hz"])
    assert js["verdicts"] and js["verdicts"] == cmp.verdicts
    with pytest.raises(dataclasses.FrozenInstanceError):
        cmp.verdicts = []
