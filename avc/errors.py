"""The errors avc raises for bad input: one family a Python user can catch.

``except avc.AvcError`` catches every one of them; each concrete class is also the built-in a Python
user expects (``InputError`` a ``ValueError``, ``InputTypeError`` a ``TypeError``), so
``except ValueError`` works as it does with numpy and scipy.

A message starts with the name of the API parameter it is about (``"taps: must be an integer >= 1,
got 0"``), and the exception carries that name in ``parameter``. The library speaks in its own
parameter names; only the command line translates them to its flags (``--taps``), and it picks its
exit status by the exception's class, never by reading the message.
"""
from __future__ import annotations

import functools


class AvcError(Exception):
    """Base class of every error avc raises for bad input.

    Parameters
    ----------
    message : str
        What is wrong and what is allowed, in the user's terms.
    parameter : str, optional
        The API parameter (or scenario key) the message is about, when there is one.
    """

    def __init__(self, message: str = "", *, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter


class InputError(AvcError, ValueError):
    """An argument has a wrong value: out of range, unknown name, inconsistent with another."""


class InputTypeError(AvcError, TypeError):
    """An argument has a wrong type (a float where a count is asked, a string for an array)."""


class ScenarioError(InputError):
    """A scenario value is missing, of the wrong type or out of range."""


class StabilityError(InputError):
    """A requested step size or setting cannot converge."""


class WorkLimitError(InputError):
    """A run would take more time or memory than the documented limit (pass ``allow_large=True``)."""


def as_avc_error(exc: BaseException) -> AvcError | None:
    """The AvcError a plant or controllers input error becomes at avc's edge (None for anything else).

    Chosen by class: a stability error stays one, a TypeError becomes :class:`InputTypeError`, a
    ValueError :class:`InputError`; message and ``parameter`` are kept."""
    from controllers.errors import ControllerError, ControllerStabilityError
    from plant.errors import PlantError

    if isinstance(exc, AvcError) or not isinstance(exc, (PlantError, ControllerError)):
        return None
    if isinstance(exc, ControllerStabilityError):
        cls = StabilityError
    elif isinstance(exc, TypeError):
        cls = InputTypeError
    else:
        cls = InputError
    return cls(str(exc), parameter=exc.parameter)


def translate_errors(fn):
    """Decorate a public avc function: the input errors of plant and controllers raised inside it
    leave as the AvcError of :func:`as_avc_error` (chained to the original)."""

    @functools.wraps(fn)
    def public(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            new = as_avc_error(exc)
            if new is None:
                raise
            raise new from exc

    return public
