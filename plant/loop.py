"""The loop-facing plant: any linear time-invariant plant, discrete at fs, in real 2x2 blocks.

A :class:`Plant` is what the closed-loop (FxLMS) kernel runs on. Its state matrix is block-diagonal
with real 2x2 blocks, stored flat so that one sample costs a few multiply-adds per block:

    s_i(n+1) = A_i s_i(n) + sum_k b[k, :, i] u_k(n)          A_i = [[a[0,i], a[1,i]], [a[2,i], a[3,i]]]
    y_o(n)   = sum_i c[o, 0, i] s_i0(n) + c[o, 1, i] s_i1(n) + sum_k d[o, k] u_k(n)

with every input u_k held constant over the sample (ZOH). A plant that came from a continuous model
also keeps the continuous block matrices (``ac``, ``bc``), so that a continuous input that is *not*
held (a transmission error, a tone) can be propagated exactly (:meth:`Plant.tone_gains`).

Constructors:

* :meth:`Plant.from_discrete_modal`: the rotor's ZOH modal plant (:mod:`plant.discrete`);
* :meth:`Plant.from_modal`: modal data (natural frequencies, damping, mode shapes at the inputs and
  outputs), rigid-body modes allowed;
* :meth:`Plant.from_statespace`: a python-control ``StateSpace``/``TransferFunction`` or a scipy
  ``lti``/``dlti``, continuous (exact ZOH at ``fs_hz``) or discrete. A general state space is brought
  to real 2x2 blocks by an eigen-decomposition; a defective state matrix (a Jordan block, such as a
  double integrator written as a state space) has no such form and is refused.

The constructors and the realisation machinery they use live in :mod:`plant.realize` (Plant inherits
the classmethods from :class:`plant.realize.PlantConstructors`); the argument checks in
:mod:`plant._validate`.

Units: SI inside (s, rad/s, and whatever units the plant's inputs and outputs carry); Hz only at the
edges (``fs_hz``, ``f_hz``, ``block_f_hz``). Bad input raises ValueError naming the parameter (plant
never imports avc; the avc layer turns it into InputError).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from plant._validate import _index, _int_at_least, _names, _real_array, _resolve
from plant.checks import CHECK
from plant.realize import DEFECTIVE_COND, DEFECTIVE_RESIDUAL, PlantConstructors  # noqa: F401 (re-exported)
from plant.errors import PlantInputError


MEMO_SIZE = 256   # derived values kept per plant (:meth:`Plant.memo`)


def _frozen(x: np.ndarray) -> np.ndarray:
    """A read-only copy of ``x`` (a plant's arrays never change after construction)."""
    y = np.array(x, dtype=float, order="C", copy=True)
    y.flags.writeable = False
    return y


@dataclass(frozen=True)
class Plant(PlantConstructors):
    """A linear time-invariant plant, discrete at fs_hz, in real 2x2 blocks (block-diagonal A).

    Block i has state s_i = [s_i0, s_i1]; per sample (ZOH inputs held over the sample)::

        s_i(n+1) = A_i s_i(n) + sum_k b[k, :, i] u_k(n)      A_i = [[a[0,i], a[1,i]], [a[2,i], a[3,i]]]
        y_o(n)   = sum_i c[o, 0, i] s_i0(n) + c[o, 1, i] s_i1(n) + sum_k d[o, k] u_k(n)

    Build one with :meth:`from_statespace`, :meth:`from_modal` or :meth:`from_discrete_modal`; the
    direct constructor validates and normalises its arguments (arrays become C-contiguous float64,
    role names become indices).

    Parameters
    ----------
    fs_hz : float
        Sample rate [Hz].
    a : ndarray, shape (4, n_blocks)
        a11, a12, a21, a22 of each discrete block.
    b : ndarray, shape (n_in, 2, n_blocks)
        ZOH input gains (state increment per unit input held over one sample).
    c : ndarray, shape (n_out, 2, n_blocks)
        Output gains.
    d : ndarray, shape (n_out, n_in)
        Direct feedthrough.
    input_names, output_names : tuple of str
        One unique name per input / output.
    disturbance_inputs : tuple of int or str
        Inputs driven by the disturbance (may be empty).
    actuator_inputs : tuple of int or str
        Inputs driven by the controller (at least one; disjoint from ``disturbance_inputs``).
    error_outputs : tuple of int or str
        Outputs the controller minimises (at least one).
    ac : ndarray, shape (4, n_blocks), optional
        The continuous block matrices (None: a discrete-only plant).
    bc : ndarray, shape (n_in, 2, n_blocks), optional
        Continuous input matrix in the block basis (given together with ``ac``).
    block_f_hz, block_zeta : ndarray, shape (n_blocks,), optional
        Natural frequency [Hz] and damping ratio of each block (information only; 0 for a rigid-body
        mode, a block of real poles and a padding block).
    n_dropped : int
        Modes removed by truncation (rotor).
    source : str
        Where the plant came from: "rotor", "statespace", "transferfunction", "modal", "lti", "dlti".

    Notes
    -----
    An unstable plant is a legitimate LTI plant and is accepted; an adaptive loop around it is not
    meaningful, and it is the loop's stability check that refuses it.
    A padding block state (from an odd number of real poles, always the last state) has
    a = b = c = 0 (no coupling, no input, no output, discrete pole 0) and bc = 0; its continuous
    entry ac[3] is a placeholder pole at -1000 fs rad/s (exp(-1000) == 0.0), so that
    j nu I - Ac is never singular for it. It can never change an output.

    Examples
    --------
    >>> import numpy as np
    >>> p = Plant.from_modal([2 * np.pi * 100.0], 0.02, [[1.0]], [[1.0]], fs_hz=10_000.0)
    >>> p.n_blocks, p.n_in, p.n_out, p.actuator_inputs, p.error_outputs
    (1, 1, 1, (0,), (0,))
    """

    fs_hz: float
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    input_names: tuple
    output_names: tuple
    disturbance_inputs: tuple
    actuator_inputs: tuple
    error_outputs: tuple
    ac: np.ndarray | None = None
    bc: np.ndarray | None = None
    block_f_hz: np.ndarray | None = None
    block_zeta: np.ndarray | None = None
    n_dropped: int = 0
    source: str = ""

    # ------------------------------------------------------------------ validation
    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        fs = CHECK.rate_hz(self.fs_hz, "fs_hz")
        put("fs_hz", fs)
        a = _real_array(self.a, "a", ndim=2)
        if a.shape[0] != 4:
            raise PlantInputError(f"a: expected shape (4, n_blocks) (a11, a12, a21, a22 per block), got {a.shape}",
                                  parameter="a")
        nb = a.shape[1]
        b = _real_array(self.b, "b", ndim=3)
        c = _real_array(self.c, "c", ndim=3)
        if b.shape[1:] != (2, nb) or b.shape[0] < 1:
            raise PlantInputError(f"b: expected shape (n_in >= 1, 2, {nb}), got {b.shape}", parameter="b")
        if c.shape[1:] != (2, nb) or c.shape[0] < 1:
            raise PlantInputError(f"c: expected shape (n_out >= 1, 2, {nb}), got {c.shape}", parameter="c")
        n_in, n_out = b.shape[0], c.shape[0]
        d = _real_array(self.d, "d", ndim=2)
        if d.shape != (n_out, n_in):
            raise PlantInputError(f"d: expected shape (n_out, n_in) = ({n_out}, {n_in}), got {d.shape}", parameter="d")
        for k, v in (("a", a), ("b", b), ("c", c), ("d", d)):
            put(k, _frozen(v))
        if (self.ac is None) != (self.bc is None):
            raise PlantInputError("ac, bc: give both (a continuous plant) or neither (a discrete-only plant)",
                                  parameter="ac")
        if self.ac is not None:
            ac = _real_array(self.ac, "ac", ndim=2)
            bc = _real_array(self.bc, "bc", ndim=3)
            if ac.shape != (4, nb):
                raise PlantInputError(f"ac: expected shape (4, {nb}), got {ac.shape}", parameter="ac")
            if bc.shape != (n_in, 2, nb):
                raise PlantInputError(f"bc: expected shape ({n_in}, 2, {nb}), got {bc.shape}", parameter="bc")
            put("ac", _frozen(ac))
            put("bc", _frozen(bc))
        for k in ("block_f_hz", "block_zeta"):
            v = getattr(self, k)
            if v is not None:
                v = _real_array(v, k, ndim=1)
                if v.shape != (nb,):
                    raise PlantInputError(f"{k}: expected shape ({nb},), got {v.shape}", parameter=k)
                put(k, _frozen(v))
        put("input_names", _names(self.input_names, n_in, "input_names"))
        put("output_names", _names(self.output_names, n_out, "output_names"))
        dist = self._resolve(self.disturbance_inputs, "disturbance_inputs", self.input_names, n_in, "input")
        act = self._resolve(self.actuator_inputs, "actuator_inputs", self.input_names, n_in, "input")
        err = self._resolve(self.error_outputs, "error_outputs", self.output_names, n_out, "output")
        if not act:
            raise PlantInputError("actuator_inputs: at least one actuator input is needed", parameter="actuator_inputs")
        if not err:
            raise PlantInputError("error_outputs: at least one error output is needed", parameter="error_outputs")
        both = sorted(set(dist) & set(act))
        if both:
            raise PlantInputError(f"actuator_inputs: input(s) {[self.input_names[i] for i in both]} are also "
                                  "disturbance_inputs; an input is either a disturbance or an actuator",
                                  parameter="actuator_inputs")
        put("disturbance_inputs", dist)
        put("actuator_inputs", act)
        put("error_outputs", err)
        if isinstance(self.n_dropped, bool) or not isinstance(self.n_dropped, (int, np.integer)) or self.n_dropped < 0:
            raise PlantInputError(f"n_dropped: expected an int >= 0, got {self.n_dropped!r}", parameter="n_dropped")
        put("n_dropped", int(self.n_dropped))
        if not isinstance(self.source, str):
            raise PlantInputError(f"source: expected a str, got {self.source!r}", parameter="source")

    _resolve = staticmethod(_resolve)

    def memo(self, key, make):
        """A value derived from this plant, computed once: ``make()`` at the first call with ``key`` (a
        hashable description of what is derived), the stored value after. The plant is immutable (its
        arrays are read-only copies), so a stored value never goes stale; a copy made with
        ``dataclasses.replace`` starts empty."""
        store = self.__dict__.setdefault("_memo", {})
        if key not in store:
            if len(store) >= MEMO_SIZE:
                store.clear()
            store[key] = make()
        return store[key]

    # ------------------------------------------------------------------ sizes and names
    @property
    def n_blocks(self) -> int:
        """Number of 2x2 blocks (the state has 2 * n_blocks entries)."""
        return int(self.a.shape[1])

    @property
    def n_in(self) -> int:
        """Number of inputs."""
        return int(self.b.shape[0])

    @property
    def n_out(self) -> int:
        """Number of outputs."""
        return int(self.c.shape[0])

    @property
    def dt_s(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.fs_hz

    @property
    def continuous(self) -> bool:
        """True if the plant keeps its continuous block matrices (``ac`` is not None)."""
        return self.ac is not None

    def index_in(self, name) -> int:
        """Index of an input.

        Parameters
        ----------
        name : str or int
            An input name or an index 0..n_in-1.

        Returns
        -------
        int

        Examples
        --------
        >>> p = Plant.from_modal([0.0], 0.0, [[1.0], [2.0]], [[1.0]], 1000.0, input_names=("te", "act"))
        >>> p.index_in("act")
        1
        """
        return _index(name, self.input_names, self.n_in, "input", "name")

    def index_out(self, name) -> int:
        """Index of an output.

        Parameters
        ----------
        name : str or int
            An output name or an index 0..n_out-1.

        Returns
        -------
        int

        Examples
        --------
        >>> p = Plant.from_modal([0.0], 0.0, [[1.0]], [[1.0]], 1000.0, output_names=("housing",))
        >>> p.index_out("housing")
        0
        """
        return _index(name, self.output_names, self.n_out, "output", "name")

    def select(self, disturbance_inputs=None, actuator_inputs=None, error_outputs=None) -> "Plant":
        """The same plant with another role assignment (None keeps a role as it is).

        Parameters
        ----------
        disturbance_inputs, actuator_inputs : sequence of str or int, optional
            Input names or indices.
        error_outputs : sequence of str or int, optional
            Output names or indices.

        Returns
        -------
        Plant

        Examples
        --------
        >>> p = Plant.from_modal([0.0], 0.0, [[1.0], [2.0]], [[1.0]], 1000.0, input_names=("te", "act"))
        >>> p.select(disturbance_inputs=["te"], actuator_inputs=["act"]).disturbance_inputs
        (0,)
        """
        kw = {}
        for k, v in (("disturbance_inputs", disturbance_inputs), ("actuator_inputs", actuator_inputs),
                     ("error_outputs", error_outputs)):
            if v is not None:
                kw[k] = v
        return dataclasses.replace(self, **kw)

    def _sel(self, sel, what):
        if sel is None:
            return list(range(self.n_in if what == "input" else self.n_out))
        if isinstance(sel, (str, int, np.integer)):
            sel = [sel]
        f = self.index_in if what == "input" else self.index_out
        return [f(s) for s in sel]

    # ------------------------------------------------------------------ responses
    def frequency_response(self, f_hz, inputs=None, outputs=None) -> np.ndarray:
        """Discrete (ZOH) frequency response C (zI - A)^{-1} B + D at z = exp(j 2 pi f / fs).

        This is the response to an input held over each sample (a DAC-driven actuator), evaluated
        per block by the closed-form 2x2 inverse.

        Parameters
        ----------
        f_hz : float or array_like
            Frequencies [Hz].
        inputs, outputs : sequence of str or int, or str or int, optional
            The inputs / outputs to return (default all).

        Returns
        -------
        ndarray, complex, shape (n_f, n_out_sel, n_in_sel)
            Output units per input unit.

        Examples
        --------
        >>> p = Plant.from_modal([0.0], 0.0, [[1.0]], [[1.0]], 1000.0)    # ZOH double integrator
        >>> h = p.frequency_response([10.0])
        >>> h.shape
        (1, 1, 1)
        """
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        ii, oo = self._sel(inputs, "input"), self._sel(outputs, "output")
        z = np.exp(2j * np.pi * f / self.fs_hz)
        x0, x1 = _solve_blocks(self.a, z, self.b[ii, 0][None], self.b[ii, 1][None])  # (n_f, n_i, nb)
        return _outputs(self.c[oo], self.d[np.ix_(oo, ii)], x0, x1)

    def _tone_matrix(self, nu):
        """Per block the 2x2 M(nu) = (j nu I - Ac)^{-1} (e^{j nu T} I - A), shape (4, n_f, nb)."""
        T = self.dt_s
        jn = 1j * nu[:, None]
        c11, c12, c21, c22 = (x[None, :] for x in self.ac)
        a11, a12, a21, a22 = (x[None, :] for x in self.a)
        e = np.exp(jn * T)
        p11, p12, p21, p22 = jn - c11, -c12, -c21, jn - c22
        q11, q12, q21, q22 = e - a11, -a12, -a21, e - a22
        with np.errstate(divide="ignore", invalid="ignore"):
            det = p11 * p22 - p12 * p21
            m11 = (p22 * q11 - p12 * q21) / det
            m12 = (p22 * q12 - p12 * q22) / det
            m21 = (-p21 * q11 + p11 * q21) / det
            m22 = (-p21 * q12 + p11 * q22) / det
        m = np.array([m11, m12, m21, m22])
        # where j nu is (nearly) a pole of a block, the closed form loses digits (0/0 at a pole):
        # evaluate the defining integral int_0^T e^{Ac (T - s)} e^{j nu s} ds by the expm of
        # [[Ac, I], [0, j nu I]] T instead (its top-right 2x2).
        tr = c11 + c22
        dt_ = c11 * c22 - c12 * c21
        root = np.sqrt(tr * tr / 4.0 - dt_ + 0j)
        gap = np.minimum(np.abs(jn - tr / 2 - root), np.abs(jn - tr / 2 + root)) * T
        bad = np.nonzero(gap < 1e-3)
        if bad[0].size:
            aug = np.zeros((bad[0].size, 4, 4), dtype=complex)
            aug[:, 0, 0], aug[:, 0, 1] = self.ac[0][bad[1]], self.ac[1][bad[1]]
            aug[:, 1, 0], aug[:, 1, 1] = self.ac[2][bad[1]], self.ac[3][bad[1]]
            aug[:, 0, 2] = aug[:, 1, 3] = 1.0
            aug[:, 2, 2] = aug[:, 3, 3] = jn[bad[0], 0]
            top = expm(aug * T)[:, :2, 2:]
            m[:, bad[0], bad[1]] = top.reshape(-1, 4).T
        return m

    def tone_gains(self, nu_rad_s, input) -> np.ndarray:
        """Exact one-sample state increment per unit continuous input exp(j nu t) (not held).

        Over one sample, s(n+1) = A s(n) + exp(j nu n T) G with, per block,
        G_i = (j nu I - Ac_i)^{-1} (exp(j nu T) I - A_i) bc_i = int_0^T exp(Ac_i (T - s)) bc_i exp(j nu s) ds.
        For the rotor this is :func:`plant.discrete.sinusoid_input_gains` times the input's modal
        participation. Near a pole of a block (j nu within 1e-3 / T of it) the integral is evaluated
        by a matrix exponential instead of the closed form.

        Parameters
        ----------
        nu_rad_s : float
            Angular frequency of the input [rad/s].
        input : str or int
            The input (name or index).

        Returns
        -------
        ndarray, complex, shape (n_blocks, 2)

        Raises
        ------
        ValueError
            For a discrete-only plant (no continuous input exists).

        Examples
        --------
        >>> p = Plant.from_modal([2 * np.pi * 50.0], 0.05, [[1.0]], [[1.0]], 1000.0)
        >>> p.tone_gains(2 * np.pi * 20.0, 0).shape
        (1, 2)
        """
        if not self.continuous:
            raise PlantInputError(f"nu_rad_s: tone_gains needs a continuous plant; this one (source {self.source!r}) is discrete-only; "
                             "it has no continuous input (use its ZOH gains b)", parameter="nu_rad_s")
        k = self.index_in(input)
        nu = np.array([float(nu_rad_s)])
        m = self._tone_matrix(nu)[:, 0]  # (4, nb)
        g0 = m[0] * self.bc[k, 0] + m[1] * self.bc[k, 1]
        g1 = m[2] * self.bc[k, 0] + m[3] * self.bc[k, 1]
        return np.stack([g0, g1], axis=1)

    def tone_response(self, f_hz, inputs=None, outputs=None) -> np.ndarray:
        """Sampled steady response to a continuous (not held) tone input.

        For a continuous plant this equals the continuous frequency response C (j w I - Ac)^{-1} Bc + D
        at w = 2 pi f, whatever fs (no ZOH image error). For a discrete-only plant the input is a
        sampled sequence exp(j w n T) and the result is :meth:`frequency_response`.

        Parameters
        ----------
        f_hz : float or array_like
            Tone frequencies [Hz].
        inputs, outputs : sequence of str or int, or str or int, optional
            The inputs / outputs to return (default all).

        Returns
        -------
        ndarray, complex, shape (n_f, n_out_sel, n_in_sel)

        Examples
        --------
        >>> p = Plant.from_modal([2 * np.pi * 50.0], 0.05, [[1.0]], [[1.0]], 1000.0)
        >>> h = p.tone_response([20.0])[0, 0, 0]
        >>> w, wn = 2 * np.pi * 20.0, 2 * np.pi * 50.0
        >>> bool(abs(h - 1 / (wn**2 - w**2 + 2j * 0.05 * wn * w)) < 1e-12 * abs(h))
        True
        """
        if not self.continuous:
            return self.frequency_response(f_hz, inputs, outputs)
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        ii, oo = self._sel(inputs, "input"), self._sel(outputs, "output")
        nu = 2.0 * np.pi * f
        m = self._tone_matrix(nu)[:, :, None, :]  # (4, n_f, 1, nb)
        b0, b1 = self.bc[ii, 0][None], self.bc[ii, 1][None]  # (1, n_i, nb)
        g0 = m[0] * b0 + m[1] * b1
        g1 = m[2] * b0 + m[3] * b1
        x0, x1 = _solve_blocks(self.a, np.exp(1j * nu * self.dt_s), g0, g1)
        return _outputs(self.c[oo], self.d[np.ix_(oo, ii)], x0, x1)

    def impulse_response(self, n_taps, input, output, delay_samples=0) -> np.ndarray:
        """Response of one output to a unit pulse held one sample on one input, delayed.

        h[delay] = d[o, k]; h[delay + m] = c_o A^{m-1} b_k for m >= 1; h = 0 before the delay.

        Parameters
        ----------
        n_taps : int
            Length of the response [samples], >= 1.
        input : str or int
            The input (name or index).
        output : str or int
            The output (name or index).
        delay_samples : int, optional
            Pure delay put in front [samples], >= 0.

        Returns
        -------
        ndarray, float, shape (n_taps,)
            Output units per input unit.

        Examples
        --------
        >>> p = Plant.from_modal([0.0], 0.0, [[1.0]], [[1.0]], 10.0)   # x'' = u, T = 0.1 s
        >>> [round(float(v), 6) for v in p.impulse_response(4, 0, 0)]
        [0.0, 0.005, 0.015, 0.025]
        """
        n = _int_at_least(n_taps, "n_taps", 1)
        dl = _int_at_least(delay_samples, "delay_samples", 0)
        k, o = self.index_in(input), self.index_out(output)
        h = np.zeros(n)
        if dl >= n:
            return h
        h[dl] = self.d[o, k]
        a11, a12, a21, a22 = self.a
        c0, c1 = self.c[o, 0], self.c[o, 1]
        s0, s1 = self.b[k, 0].copy(), self.b[k, 1].copy()
        for m in range(dl + 1, n):
            h[m] = c0 @ s0 + c1 @ s1
            s0, s1 = a11 * s0 + a12 * s1, a21 * s0 + a22 * s1
        return h


# ---------------------------------------------------------------------- helpers
def _solve_blocks(a, z, g0, g1):
    """(zI - A_i)^{-1} [g0, g1] per block, z (n_f,), g (n_f or 1, n_i, nb) -> two (n_f, n_i, nb)."""
    a11, a12, a21, a22 = a
    zz = z[:, None, None]
    det = (zz - a11) * (zz - a22) - a12 * a21
    x0 = ((zz - a22) * g0 + a12 * g1) / det
    x1 = (a21 * g0 + (zz - a11) * g1) / det
    return x0, x1


def _outputs(c, d, x0, x1):
    """y = c . x + d for block states x0, x1 (n_f, n_i, nb) -> (n_f, n_o, n_i)."""
    return (np.einsum("ob,fib->foi", c[:, 0], x0) + np.einsum("ob,fib->foi", c[:, 1], x1)
            + d[None].astype(complex))
