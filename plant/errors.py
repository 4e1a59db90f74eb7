"""The errors plant raises for bad input (plant imports neither avc nor controllers).

Each carries ``parameter``, the name of the argument it is about, and its message starts with that
name; ``PlantInputError`` is a ValueError, ``PlantTypeError`` a TypeError. The avc layer re-raises
them as ``avc.errors.InputError`` / ``InputTypeError`` with the same ``parameter``.
"""
from __future__ import annotations


class PlantError(Exception):
    """Base class of plant's input errors; ``parameter`` names the argument (or None)."""

    def __init__(self, message: str = "", *, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter


class PlantInputError(PlantError, ValueError):
    """An argument of a plant function has a wrong value (range, shape, unknown name)."""


class PlantTypeError(PlantError, TypeError):
    """An argument of a plant function has a wrong type."""
