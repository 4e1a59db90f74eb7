"""The Sphinx documentation in docs/ builds with warnings as errors (a docstring with bad RST fails
here), and its API page documents every name of avc.__all__."""
import re
import subprocess
import sys
from pathlib import Path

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
