"""Only the editable install's byte-compilation; everything else about the build is in pyproject.toml.

``pip install .`` byte-compiles the installed modules; ``pip install -e .`` (the README's commands) does
not: setuptools turns it off for editable wheels. Python then writes each module's .pyc at its first
import, unless PYTHONDONTWRITEBYTECODE is set (as on this project's own machines and CI), where every
``avc`` command compiled its ~80 modules from source again: 0.14-0.3 s of a 4-6 s ``avc compare``. So
the editable install compiles them in place (``__pycache__`` beside the sources, ignored by git). An
edited module's .pyc no longer matches its source and Python compiles that one afresh, as without it.
"""
from pathlib import Path

from setuptools import setup
from setuptools.command.editable_wheel import editable_wheel

PACKAGES = ("avc", "jit_cache", "plant", "controllers", "benchmarks")


class editable_wheel_compiled(editable_wheel):
    """setuptools' editable wheel, then the project's packages byte-compiled where they are."""

    def run(self):
        super().run()
        import compileall

        root = Path(__file__).resolve().parent
        for name in PACKAGES:
            try:
                compileall.compile_dir(str(root / name), quiet=1)
            except OSError:       # (a read-only checkout: the modules compile at import, as before)
                pass


setup(cmdclass={"editable_wheel": editable_wheel_compiled})
