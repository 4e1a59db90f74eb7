"""avc.__version__ and ``avc --version`` both come from the installed distribution's metadata."""
import subprocess
import sys
from importlib.metadata import version

import avc


def test_version_is_the_package_metadata():
    assert avc.__version__ == version("avc")
    assert avc.__version__ != "0+unknown"        # the fallback is for a tree that was never installed


def test_cli_version_prints_the_metadata_version():
    out = subprocess.run([sys.executable, "-m", "avc", "--version"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == f"avc {version('avc')}\n"
    assert out.stderr == ""
