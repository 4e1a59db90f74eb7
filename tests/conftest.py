import os
import subprocess
import sys

import pytest

from avc.scenario import load_scenario


@pytest.fixture(scope="session")
def baseline():
    return load_scenario()


def run_cli(*args, timeout=3600):
    """Run ``python -m avc ARGS`` as a subprocess; returns CompletedProcess (text). The timeout only
    guards against a hang (an hour): on a loaded machine a run may take many times its quiet time."""
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return subprocess.run([sys.executable, "-m", "avc", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture
def cli():
    return run_cli
