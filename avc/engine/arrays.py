"""From a :class:`plant.loop.Plant` (and what drives it) to the arrays the fused loop steps.

* :func:`loop_arrays`: the plant's blocks, actuator/disturbance gains, error and displacement rows;
* :class:`Tone`: a continuous tone on a disturbance input, entered exactly (not held): over each
  sample the state moves by Re(G(order w) A e^{j order phi(n)}) with the exact one-sample gains
  :meth:`plant.loop.Plant.tone_gains`; a held (ZOH) tone would alias its images at fs -+ f back onto
  the line (the stiff mesh path of the rotor: -15 % at 800 Hz);
* during a run-up the same gains at the instantaneous frequency, tabulated on a uniform grid and
  interpolated per sample by cubic Lagrange (:func:`tone_grid_step_hz` for the error bound).

Units: SI; frequencies in Hz at this edge, rad/s inside the gains.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from avc.engine.kernel import LoopPlantArrays
from avc.engine.records import PlantSwitches
from avc.errors import InputError

#: interpolation error bound of the run-up tone gains, relative to T^2/2 (row 0) and T (row 1)
TONE_GRID_TOL = 1e-10


@dataclass(frozen=True)
class Tone:
    """A continuous tone Re(amplitude e^{j order phi(t)}) on one disturbance input.

    ``input``: the plant input (name or index; must be a disturbance input); ``order``: multiple of
    the reference phase phi (harmonic number); ``amplitude``: complex amplitude in the input's unit
    (|A| e^{j phase})."""

    input: object
    order: float
    amplitude: complex


def tone_grid_step_hz(fs_hz: float, order_max: float, tol: float = TONE_GRID_TOL) -> float:
    """Largest base-frequency step [Hz] of the run-up tone-gain grid for an error bound ``tol``.

    The one-sample tone gain G(nu) = int_0^T e^{A_c (T - s)} B e^{j nu s} ds is an entire function of
    nu (the resonance sits in the state recursion, not in the gain), varying on the scale 1/T whatever
    the damping, so the grid need not resolve half-power widths. With |G^(k)| <= T^k I,
    I = int_0^T |e^{A_c s} B| ds <= T^2/2 (row 0) and <= T/sqrt(1 - zeta^2) (row 1), cubic Lagrange on
    a uniform grid of step dnu errs by at most (3/128) (dnu T)^4 I. A base step df serves order h at
    dnu = 2 pi h df; the step returned makes (3/128) (2 pi h_max df T)^4 = tol (1e-10: df = 25.7 Hz /
    h_max at fs = 20 kHz). Measured on the 75-mode rotor: the error is 0.2 of the bound."""
    return (128.0 * tol / 3.0) ** 0.25 * fs_hz / (2.0 * math.pi * order_max)


def _dist_index(plant, inp) -> int:
    k = plant.index_in(inp)
    if k not in plant.disturbance_inputs:
        names = [plant.input_names[i] for i in plant.disturbance_inputs]
        raise InputError(f"tone input {inp!r} is not a disturbance input of the plant (those are {names})")
    return plant.disturbance_inputs.index(k)


def loop_arrays(plant, displacement_outputs=None, tones=(), base_hz=None) -> LoopPlantArrays:
    """The arrays of :func:`avc.engine.kernel.loop_kernel` for ``plant``'s roles.

    Parameters
    ----------
    plant : plant.loop.Plant
        Disturbance inputs, actuator inputs (J) and error outputs (K) as the plant's roles say.
    displacement_outputs : sequence of str or int, optional
        One output per actuator: the displacement at the actuator's coordinate (for a piezo stack's
        voltage window and the stroke record). None: zero rows.
    tones : sequence of :class:`Tone`
        Continuous tones entered exactly; an input that carries a tone gets no ZOH state input (its
        samples, if given, still enter the direct feedthrough).
    base_hz : float or (N,) array, optional
        The reference's base frequency [Hz] (the tone at ``order`` has order * base_hz): a float at
        constant speed; an array (linear in n) for a run-up (gains on a grid, cubic Lagrange).

    Returns
    -------
    LoopPlantArrays
        Made once per plant for a fixed speed (:meth:`plant.loop.Plant.memo`): nothing may write into
        them. They are writeable copies of the plant's read-only arrays, so that the fused loop is
        compiled for one array type only (numba types a read-only array apart).
    """
    runup = base_hz is not None and np.ndim(base_hz) > 0
    if runup and speed_steps(base_hz) is not None:    # a stepped speed: the first stretch's (plant_switches)
        base_hz, runup = float(np.asarray(base_hz)[0]), False
    if runup:
        return _loop_arrays(plant, displacement_outputs, tones, base_hz)
    key = ("loop_arrays", None if displacement_outputs is None else tuple(displacement_outputs), tuple(tones),
           None if base_hz is None else float(base_hz))
    return plant.memo(key, lambda: _loop_arrays(plant, displacement_outputs, tones, base_hz))


def _loop_arrays(plant, displacement_outputs, tones, base_hz) -> LoopPlantArrays:
    err, act, dist = list(plant.error_outputs), list(plant.actuator_inputs), list(plant.disturbance_inputs)
    J, nb = len(act), plant.n_blocks
    if displacement_outputs is None:
        cx, dxu, dxd = np.zeros((J, 2, nb)), np.zeros((J, J)), np.zeros((J, len(dist)))
    else:
        xo = [plant.index_out(o) for o in displacement_outputs]
        if len(xo) != J:
            raise InputError(f"displacement_outputs: one per actuator ({J}), got {len(xo)}",
                             parameter="displacement_outputs")
        cx, dxu, dxd = plant.c[xo], plant.d[np.ix_(xo, act)], plant.d[np.ix_(xo, dist)]
    bd = plant.b[dist].copy()
    tone_rows, orders, grid, u0, du = _tone_arrays(plant, tones, base_hz)
    for t in tones:
        bd[_dist_index(plant, t.input)] = 0.0
    def c(x):   # a writeable C-contiguous float64 copy
        return np.array(x, dtype=float, order="C", copy=True)
    return LoopPlantArrays(a=c(plant.a), bu=c(plant.b[act]), bd=c(bd), ce=c(plant.c[err]),
                           deu=c(plant.d[np.ix_(err, act)]), ded=c(plant.d[np.ix_(err, dist)]),
                           cx=c(cx), dxu=c(dxu), dxd=c(dxd), tone=c(tone_rows), tone_order=c(orders),
                           tone_grid=c(grid), grid_u0=float(u0), grid_du=float(du))


def _rows(plant, t: Tone, f_hz: float) -> np.ndarray:
    g = plant.tone_gains(2.0 * np.pi * t.order * f_hz, plant.index_in(t.input)) * complex(t.amplitude)
    return np.stack([g[:, 0].real, g[:, 0].imag, g[:, 1].real, g[:, 1].imag])


def _tone_arrays(plant, tones, base_hz):
    nb, nt = plant.n_blocks, len(tones)
    orders = np.array([float(t.order) for t in tones])
    if nt == 0:
        return np.zeros((0, 4, nb)), orders, np.zeros((0, 0, 4, nb)), 0.0, 0.0
    if base_hz is None:
        raise InputError("tones need the reference's base frequency base_hz [Hz]")
    fm = np.atleast_1d(np.asarray(base_hz, dtype=float))
    if fm.size == 1 or np.all(fm == fm[0]):
        rows = np.stack([_rows(plant, t, float(fm[0])) for t in tones])
        return rows, orders, np.zeros((nt, 0, 4, nb)), 0.0, 0.0
    N = fm.shape[0]
    f_a, f_b = float(fm[0]), float(fm[-1])
    slope = (f_b - f_a) / (N - 1)
    dev = float(np.max(np.abs(fm - (f_a + slope * np.arange(N)))))
    if not dev <= 1e-9 * float(np.max(np.abs(fm))):
        raise InputError(f"base_hz must ramp linearly in a run-up (deviation {dev:.3g} Hz from a line)",
                         parameter="base_hz")
    f_lo, f_hi = min(f_a, f_b), max(f_a, f_b)
    step = tone_grid_step_hz(plant.fs_hz, float(np.max(orders)))
    n_int = max(int(math.ceil((f_hi - f_lo) / step)), 1)
    step = (f_hi - f_lo) / n_int          # nodes 1 .. n_int + 1 span the ramp exactly
    ng = n_int + 3
    grid = np.stack([np.stack([_rows(plant, t, f_lo + (k - 1) * step) for k in range(ng)]) for t in tones])
    return np.zeros((nt, 4, nb)), orders, grid, 1.0 + (f_a - f_lo) / step, slope / step


def speed_steps(base_hz):
    """(samples, speeds) of a piecewise-constant base frequency ``base_hz`` (N,) [Hz] that changes at least
    once: the samples at which it takes a new value and those values; None for a constant or a ramp."""
    fm = np.asarray(base_hz, dtype=float)
    if fm.ndim == 0 or fm.size < 3:
        return None
    at = np.nonzero(np.diff(fm) != 0.0)[0] + 1
    # a ramp changes at (nearly) every sample; a step holds each speed over more than one sample
    if at.size == 0 or at.size > fm.size // 4 or np.any(np.diff(np.concatenate([[0], at, [fm.size]])) < 2):
        return None
    return at.astype(np.int64), fm[at]


class PlantChange(NamedTuple):
    """Another plant from sample ``at`` on: ``plant`` (plant.loop.Plant, the same roles, inputs and outputs
    as the run's) and ``transfer`` (2 nb, 2 nb): the state map from the plant before it (the physical
    displacement and velocity kept; None: the same state coordinates)."""

    at: int
    plant: object
    transfer: np.ndarray | None = None


def plant_switches(plant, displacement_outputs, tones, base_hz, changes=()) -> PlantSwitches | None:
    """The kernel's :class:`~avc.engine.records.PlantSwitches` of a run on ``plant`` whose speed ``base_hz``
    (N,) steps (:func:`speed_steps`: the tone gains of the new speed from the step on, exact) and whose plant
    changes (``changes``: :class:`PlantChange` records, increasing ``at``); None when neither happens. Every
    stretch runs at a constant speed (no run-up)."""
    fm = np.broadcast_to(np.asarray(base_hz, dtype=float), (np.size(base_hz),)) if np.ndim(base_hz) else None
    steps = speed_steps(fm) if fm is not None else None
    events = {}
    if steps is not None:
        for n, f in zip(*steps):
            events.setdefault(int(n), {})["speed"] = float(f)
    n_samples = fm.size if fm is not None else None
    for c in changes:
        if not (0 < int(c.at) and (n_samples is None or int(c.at) < n_samples)):
            raise InputError(f"plant_changes: a plant takes over inside the run (samples 1 .. N - 1), got sample "
                             f"{c.at}", parameter="plant_changes")
        events.setdefault(int(c.at), {})["change"] = c
    if not events:
        return None
    speed = float(fm[0]) if fm is not None else float(base_hz)
    current, nb = plant, plant.n_blocks
    stacks, transfers, any_map = [], [], False
    for n in sorted(events):
        ev = events[n]
        speed = ev.get("speed", speed)
        T = None
        if "change" in ev:
            current, T = ev["change"].plant, ev["change"].transfer
            if current.n_blocks != nb:
                raise InputError(f"a plant that takes over at sample {n} has {current.n_blocks} blocks, the run's "
                                 f"{nb}", parameter="drift")
        any_map = any_map or T is not None
        transfers.append(T)
        stacks.append(_loop_arrays(current, displacement_outputs, tones, speed))
    transfer = (np.stack([np.eye(2 * nb) if T is None else np.asarray(T, dtype=float) for T in transfers])
                if any_map else np.zeros((len(stacks), 0, 0)))

    def st(name):
        return np.ascontiguousarray(np.stack([getattr(a, name) for a in stacks]))
    return PlantSwitches(at=np.array(sorted(events), dtype=np.int64), transfer=np.ascontiguousarray(transfer),
                         a=st("a"), bu=st("bu"), bd=st("bd"), ce=st("ce"), deu=st("deu"), ded=st("ded"), cx=st("cx"),
                         dxu=st("dxu"), dxd=st("dxd"), tone=st("tone"))
