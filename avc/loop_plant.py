"""``avc.Plant``: the loop plant of :mod:`plant.loop` as the avc library hands it out.

It is :class:`plant.loop.Plant` (same fields, same arrays, an instance of it) whose constructors and
methods raise avc's errors: ``except avc.AvcError`` (or ``ValueError``/``TypeError``) catches a bad
``avc.Plant.from_statespace(...)``. plant may not import avc, so the translation is done here, once,
by wrapping every public callable of the base class with :func:`avc.errors.translate_errors`.
"""
from __future__ import annotations

import inspect

from avc.errors import translate_errors
from plant.loop import Plant as _LoopPlant


class Plant(_LoopPlant):
    __doc__ = _LoopPlant.__doc__


def _wrap_public_callables(cls, base):
    for name in ["__post_init__"] + [n for n in dir(base) if not n.startswith("_")]:
        raw = inspect.getattr_static(base, name)
        if isinstance(raw, classmethod):
            setattr(cls, name, classmethod(translate_errors(raw.__func__)))
        elif isinstance(raw, staticmethod):
            setattr(cls, name, staticmethod(translate_errors(raw.__func__)))
        elif inspect.isfunction(raw):
            setattr(cls, name, translate_errors(raw))


_wrap_public_callables(Plant, _LoopPlant)
