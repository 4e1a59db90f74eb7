"""The Sphinx documentation in docs/ builds with warnings as errors (a docstring with bad RST fails
here), its API page documents every name of avc.__all__, and the physical numbers its pages quote
are the model's, to the printed digits."""
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import avc

DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.fixture(scope="module")
def html(tmp_path_factory):
    out = tmp_path_factory.mktemp("docs_html")
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(out / ".doctrees"), str(DOCS), str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr == "", r.stderr                    # -q: only warnings would be printed
    return out


def test_docs_build_without_warnings(html):
    assert (html / "index.html").is_file()
    for page in ("rotor", "concepts", "piezo", "absorber", "fxlms", "validation", "papers", "examples", "api"):
        assert (html / f"{page}.html").is_file(), page
    # a clone has no ../shared/spec: everything a user needs is in docs/
    for src in DOCS.glob("*.rst"):
        assert "shared/spec" not in src.read_text(encoding="utf-8"), src.name


def test_api_page_documents_the_public_api(html):
    api = (html / "api.html").read_text(encoding="utf-8")
    anchors = set(re.findall(r'id="(avc\.[A-Za-z_.]+)"', api))
    assert "avc.fxlms" in anchors
    for name in avc.__all__:
        assert f"avc.{name}" in anchors, name
    for method in ("from_statespace", "from_modal", "from_discrete_modal", "frequency_response"):
        assert f"avc.Plant.{method}" in anchors, method
    # the docstring's content is there, not only its name: the numpydoc sections were rendered
    assert "Filtered-X LMS on a linear plant" in api and "Parameters" in api
    assert avc.__version__ in (html / "index.html").read_text(encoding="utf-8")


def _text(page):
    return (DOCS / f"{page}.rst").read_text(encoding="utf-8")


def _half_ulp(printed: str) -> float:
    """Half a unit of the last printed digit: the rounding a quoted number may carry."""
    return 0.5 * 10.0 ** -len(printed.split(".")[1]) if "." in printed else 0.5


MODE_ROW = re.compile(r"^(housing bounce|drive-line torsion|gear-pair torsion|shaft bending 1|shaft bending 2|mesh)"
                      r"\s+(\d+\.\d+)\b", re.M)


def test_quoted_modes_are_the_models():
    """The mode tables of rotor.rst and validation.rst (the ROSS golden values) are this model's modes
    to the printed digits."""
    from plant.modal import modal_solution
    from plant.rotor import build_rotor

    m = build_rotor()
    f = modal_solution(m.M, m.K, 0.05).f_hz
    fe = f[f > 0]
    ours = {"housing bounce": fe[0], "drive-line torsion": fe[1], "gear-pair torsion": fe[2],
            "shaft bending 1": fe[3], "shaft bending 2": fe[4], "mesh": f[abs(f - 6927.0).argmin()]}
    for page in ("rotor", "validation"):
        rows = dict(MODE_ROW.findall(_text(page)))
        assert sorted(rows) == sorted(ours), page
        for k, printed in rows.items():
            assert abs(float(printed) - ours[k]) <= _half_ulp(printed), (page, k, printed, ours[k])


def test_quoted_forces_and_crosspoints_are_the_models(baseline):
    """concepts.rst: the required forces at 300 Hz and the parametric cross-points, to the printed digits."""
    from avc.studies.frequency import parametric_study

    text = _text("concepts")
    study = avc.concept_study(baseline)
    i = int(np.argmin(np.abs(study.f_hz - 300.0)))
    forces = dict(re.findall(r"^``(c\w+)``\s+(\d+\.\d+)$", text, re.M))
    assert sorted(forces) == ["c1_force", "c1_torque", "c2", "c3", "c4"]
    for c, printed in forces.items():
        assert abs(float(printed) - study.force_n(c)[i]) <= _half_ulp(printed), (c, printed)
    scale = {"2e7 N/m": 1.0, "x 0.5": 0.5, "x 2": 2.0}
    quoted = {(float(d), scale[s]): f for d, s, f in re.findall(
        r"^(\d+\.\d+)(?: \(baseline\))?\s+(2e7 N/m|x 0\.5|x 2)\s+(\d+\.\d+)$", text, re.M)}
    assert len(quoted) == 5
    for r in parametric_study(baseline):
        printed = quoted[r["shaft_diameter_mm"], r["bearing_stiffness_scale"]]
        assert abs(float(printed) - r["crosspoint_hz"]) <= _half_ulp(printed), (r["shaft_diameter_mm"], printed)
    assert f"at {study.crosspoint_hz:.1f} Hz" in text


def test_quoted_absorber_constants_are_the_models():
    """absorber.rst: the coupling rates, omega_1, the bandwidths and the rotor targets, as printed."""
    from plant import absorber as A
    from plant.absorber_rotor import build_rotor_absorber
    from plant.rotor import RotorParams

    text = " ".join(_text("absorber").split())
    p = A.AbsorberParams()
    mc, mc2 = A.modal_constants(p), A.modal_constants(p, "eq2")
    assert f"{mc['kappa']:.4f} (physical rate {mc['kappa_phys_rad_s']:.1f} rad/s) in the paper's model" in text
    assert f"{mc2['kappa']:.4f} ({mc2['kappa_phys_rad_s']:.1f} rad/s) in Eq. 2" in text
    assert f"= {1 / np.sqrt(mc['mbar']):.3f} times too strong" in text
    assert f"avc: {A.omega1_rad_s(p) / 1e4:.5f}e4" in text
    bw = A.bandwidth(p)
    assert f"±{bw['half_max']['sigma2']:.4f} for half the maximum, ±{bw['max_over_sqrt2']['sigma2']:.4f}" in text
    for target in ("mesh", "torsion"):
        f_t = build_rotor_absorber(RotorParams(), 0.02, 0.03, 0.007, target).target_f_hz
        assert (f"{f_t:.2f} Hz" if target == "mesh" else f"{f_t:.3f} Hz") in text, (target, f_t)


def test_no_module_cites_the_specification_folder():
    """A clone has no ../shared/spec: the code, the scenarios and the help cite the project's docs/
    instead (issue 22, item 8)."""
    root = Path(__file__).resolve().parent.parent
    cited = []
    for pkg in ("avc", "plant", "controllers", "jit_cache", "benchmarks", "examples"):
        for path in (root / pkg).rglob("*"):
            if path.suffix in (".py", ".toml") and "__pycache__" not in path.parts:
                text = path.read_text()
                for name in ("shared/spec", "gear_rotor.md", "absorber.md", "fxlms.md"):
                    if name in text:
                        cited.append(f"{path.relative_to(root)}: {name}")
    assert cited == []
    for page in ("rotor", "concepts", "piezo", "absorber", "fxlms"):
        assert (root / "docs" / f"{page}.rst").is_file()
