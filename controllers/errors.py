"""The errors controllers raises for bad input (controllers imports neither avc nor plant).

Each carries ``parameter``, the name of the argument it is about, and its message starts with that
name. The avc layer re-raises them as ``avc.errors`` classes with the same ``parameter``
(``ControllerStabilityError`` as ``StabilityError``).
"""
from __future__ import annotations


class ControllerError(Exception):
    """Base class of controllers' input errors; ``parameter`` names the argument (or None)."""

    def __init__(self, message: str = "", *, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter


class ControllerInputError(ControllerError, ValueError):
    """Invalid controller setting or stability-bound input (the message names the field and what is allowed)."""


class ControllerTypeError(ControllerError, TypeError):
    """A controller setting of the wrong type."""


class ControllerStabilityError(ControllerInputError):
    """A requested step size lies beyond the stability bound."""
