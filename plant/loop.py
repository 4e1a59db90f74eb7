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

Units: SI inside (s, rad/s, and whatever units the plant's inputs and outputs carry); Hz only at the
edges (``fs_hz``, ``f_hz``, ``block_f_hz``). Bad input raises ValueError naming the parameter (plant
never imports avc; the avc layer turns it into InputError).
"""
from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, matrix_balance

from plant.discrete import DiscreteModalPlant, zoh_mode

_KINDS = ("disp", "vel", "acc")
#: eigenvector-basis condition number above which a state matrix counts as defective
DEFECTIVE_COND = 1e10
#: relative reconstruction error of A from its eigen-decomposition above which A counts as defective
DEFECTIVE_RESIDUAL = 1e-8
# a padding state's continuous pole [in units of fs, rad/s]: exp(-1000) is exactly 0.0 in float64
_PAD_POLE_FS = -1000.0


@dataclass(frozen=True)
class Plant:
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
        fs = _positive_finite(self.fs_hz, "fs_hz")
        put("fs_hz", fs)
        a = _real_array(self.a, "a", ndim=2)
        if a.shape[0] != 4:
            raise ValueError(f"a: expected shape (4, n_blocks) (a11, a12, a21, a22 per block), got {a.shape}")
        nb = a.shape[1]
        b = _real_array(self.b, "b", ndim=3)
        c = _real_array(self.c, "c", ndim=3)
        if b.shape[1:] != (2, nb) or b.shape[0] < 1:
            raise ValueError(f"b: expected shape (n_in >= 1, 2, {nb}), got {b.shape}")
        if c.shape[1:] != (2, nb) or c.shape[0] < 1:
            raise ValueError(f"c: expected shape (n_out >= 1, 2, {nb}), got {c.shape}")
        n_in, n_out = b.shape[0], c.shape[0]
        d = _real_array(self.d, "d", ndim=2)
        if d.shape != (n_out, n_in):
            raise ValueError(f"d: expected shape (n_out, n_in) = ({n_out}, {n_in}), got {d.shape}")
        for k, v in (("a", a), ("b", b), ("c", c), ("d", d)):
            put(k, v)
        if (self.ac is None) != (self.bc is None):
            raise ValueError("ac, bc: give both (a continuous plant) or neither (a discrete-only plant)")
        if self.ac is not None:
            ac = _real_array(self.ac, "ac", ndim=2)
            bc = _real_array(self.bc, "bc", ndim=3)
            if ac.shape != (4, nb):
                raise ValueError(f"ac: expected shape (4, {nb}), got {ac.shape}")
            if bc.shape != (n_in, 2, nb):
                raise ValueError(f"bc: expected shape ({n_in}, 2, {nb}), got {bc.shape}")
            put("ac", ac)
            put("bc", bc)
        for k in ("block_f_hz", "block_zeta"):
            v = getattr(self, k)
            if v is not None:
                v = _real_array(v, k, ndim=1)
                if v.shape != (nb,):
                    raise ValueError(f"{k}: expected shape ({nb},), got {v.shape}")
                put(k, v)
        put("input_names", _names(self.input_names, n_in, "input_names"))
        put("output_names", _names(self.output_names, n_out, "output_names"))
        dist = self._resolve(self.disturbance_inputs, "disturbance_inputs", self.input_names, n_in, "input")
        act = self._resolve(self.actuator_inputs, "actuator_inputs", self.input_names, n_in, "input")
        err = self._resolve(self.error_outputs, "error_outputs", self.output_names, n_out, "output")
        if not act:
            raise ValueError("actuator_inputs: at least one actuator input is needed")
        if not err:
            raise ValueError("error_outputs: at least one error output is needed")
        both = sorted(set(dist) & set(act))
        if both:
            raise ValueError(f"disturbance_inputs, actuator_inputs: input(s) {[self.input_names[i] for i in both]} "
                             "cannot be both a disturbance and an actuator input")
        put("disturbance_inputs", dist)
        put("actuator_inputs", act)
        put("error_outputs", err)
        if isinstance(self.n_dropped, bool) or not isinstance(self.n_dropped, (int, np.integer)) or self.n_dropped < 0:
            raise ValueError(f"n_dropped: expected an int >= 0, got {self.n_dropped!r}")
        put("n_dropped", int(self.n_dropped))
        if not isinstance(self.source, str):
            raise ValueError(f"source: expected a str, got {self.source!r}")

    @staticmethod
    def _resolve(sel, param, names, n, what) -> tuple:
        if sel is None:
            sel = ()
        if isinstance(sel, (str, int, np.integer)):
            sel = (sel,)
        try:
            idx = tuple(_index(s, names, n, what) for s in sel)
        except ValueError as exc:
            raise ValueError(f"{param}: {exc}") from None
        except TypeError:
            raise ValueError(f"{param}: expected a sequence of {what} names or indices, got {sel!r}") from None
        if len(set(idx)) != len(idx):
            raise ValueError(f"{param}: an {what} is listed twice in {list(sel)}")
        return idx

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
        return _index(name, self.input_names, self.n_in, "input")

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
        return _index(name, self.output_names, self.n_out, "output")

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
            raise ValueError(f"tone_gains: the plant (source {self.source!r}) is discrete-only; "
                             "it has no continuous input (use its ZOH gains b)")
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

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_discrete_modal(cls, dp: DiscreteModalPlant, output=None, outputs=None, disturbance_inputs=None,
                            actuator_inputs=None, error_outputs=None) -> "Plant":
        """The rotor's ZOH modal plant (:class:`plant.discrete.DiscreteModalPlant`) as a Plant.

        One block per kept mode, states [q, q']: a = [a11, a12, a21, a22], b[k, :, i] = [g1_i, g2_i]
        b_in[k, i], ac = [[0, 1], [-w^2, -2 zeta w]], bc[k, :, i] = [0, b_in[k, i]].
        Output kinds: "disp" (c = (c_disp, 0), d = d_disp, with the residual flexibility of dropped
        modes), "vel" (c = (0, c_disp), d = 0) and "acc" (c = (c_acc_q, c_acc_qd), d = d_acc).

        Parameters
        ----------
        dp : plant.discrete.DiscreteModalPlant
            The discrete modal plant.
        output : {"acc", "disp", "vel"}, optional
            One kind for every output of ``dp`` (names kept); default "acc" unless ``outputs`` is given.
        outputs : sequence of (str or int, str), optional
            Pick outputs and kinds, e.g. ``[("housing", "acc"), ("actuator", "disp")]``; the outputs are
            then named "<name>_<kind>" ("housing_acc", "actuator_disp"). Not together with ``output``.
        disturbance_inputs : sequence of str or int, optional
            Default ("te",) if ``dp`` has an input "te", else ().
        actuator_inputs : sequence of str or int, optional
            Default: every input that is not a disturbance input.
        error_outputs : sequence of str or int, optional
            Default: the first output.

        Returns
        -------
        Plant
            ``source == "rotor"``, ``n_dropped`` from ``dp``.

        Examples
        --------
        >>> from plant.discrete import discretize, synthetic_plant
        >>> dp = discretize(synthetic_plant(4), 20_000.0)
        >>> p = Plant.from_discrete_modal(dp, outputs=[("housing", "acc"), ("actuator", "disp")])
        >>> p.output_names, p.disturbance_inputs, p.actuator_inputs
        (('housing_acc', 'actuator_disp'), (0,), (1,))
        """
        if not isinstance(dp, DiscreteModalPlant):
            raise ValueError(f"dp: expected a plant.discrete.DiscreteModalPlant, got {type(dp).__name__}")
        if output is not None and outputs is not None:
            raise ValueError("output, outputs: give one kind for all outputs (output) or a list of "
                             "(output, kind) pairs (outputs), not both")
        onames = tuple(dp.output_names) or tuple(f"y[{j}]" for j in range(dp.n_out))
        inames = tuple(dp.input_names) or tuple(f"u[{k}]" for k in range(dp.n_in))
        if outputs is None:
            kind = "acc" if output is None else output
            _check_kind(kind, "output")
            picks = [(j, kind) for j in range(dp.n_out)]
            names = onames
        else:
            picks = []
            try:
                for item in outputs:
                    j, kind = item
                    _check_kind(kind, "outputs")
                    try:
                        picks.append((_index(j, onames, dp.n_out, "output"), kind))
                    except ValueError as exc:
                        raise ValueError(f"outputs: {exc}") from None
            except (TypeError, ValueError) as exc:
                if isinstance(exc, ValueError) and str(exc).startswith("outputs"):
                    raise
                raise ValueError(f"outputs: expected a sequence of (output, kind) pairs, got {outputs!r}") from None
            if not picks:
                raise ValueError("outputs: at least one (output, kind) pair is needed")
            names = tuple(f"{onames[j]}_{kind}" for j, kind in picks)
        n, nin = dp.n_modes, dp.n_in
        c = np.zeros((len(picks), 2, n))
        d = np.zeros((len(picks), nin))
        for r, (j, kind) in enumerate(picks):
            if kind == "disp":
                c[r, 0], d[r] = dp.c_disp[j], dp.d_disp[j]
            elif kind == "vel":
                c[r, 1] = dp.c_disp[j]
            else:
                c[r, 0], c[r, 1], d[r] = dp.c_acc_q[j], dp.c_acc_qd[j], dp.d_acc[j]
        b = np.stack([dp.g1[None, :] * dp.b_in, dp.g2[None, :] * dp.b_in], axis=1)
        w, z = dp.omega_rad_s, dp.zeta
        ac = np.array([np.zeros(n), np.ones(n), -w * w, -2.0 * z * w])
        bc = np.stack([np.zeros_like(dp.b_in), dp.b_in], axis=1)
        if disturbance_inputs is None:
            disturbance_inputs = ("te",) if "te" in inames else ()
        dist, act = _default_actuators(disturbance_inputs, actuator_inputs, inames, nin)
        return cls(fs_hz=dp.fs_hz, a=np.array([dp.a11, dp.a12, dp.a21, dp.a22]), b=b, c=c, d=d,
                   input_names=inames, output_names=names, disturbance_inputs=dist, actuator_inputs=act,
                   error_outputs=(0,) if error_outputs is None else error_outputs, ac=ac, bc=bc,
                   block_f_hz=w / (2.0 * np.pi), block_zeta=z, n_dropped=dp.n_dropped, source="rotor")

    @classmethod
    def from_modal(cls, omega_rad_s, zeta, phi_in, phi_out, fs_hz, output="disp", input_names=None,
                   output_names=None, disturbance_inputs=(), actuator_inputs=None, error_outputs=None) -> "Plant":
        """A plant from modal data, exactly ZOH-discretised per mode.

        q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = phi_in[:, i] . u and y = phi_out[:, i] . q (or q', q''),
        summed over the modes. A rigid-body mode (w = 0, zeta = 0) is a double integrator,
        A = [[1, T], [0, 1]], b = [T^2/2, T]. Negative damping (an unstable mode) is accepted (see
        :class:`Plant`, Notes). The acceleration output has the direct feedthrough
        d = phi_out phi_in^T (the acceleration at the sample instant with u(n) applied).

        Parameters
        ----------
        omega_rad_s : array_like, shape (n_modes,)
            Natural frequencies [rad/s], >= 0 (0 = rigid-body mode).
        zeta : float or array_like, shape (n_modes,)
            Modal damping ratios [-].
        phi_in : array_like, shape (n_in, n_modes)
            Modal participation of each input (mode shape at the input's point and direction).
        phi_out : array_like, shape (n_out, n_modes)
            Mode shape at each output.
        fs_hz : float
            Sample rate [Hz].
        output : {"disp", "vel", "acc"} or sequence of them, optional
            Kind of every output, or one kind per output.
        input_names, output_names : sequence of str, optional
            Default "u[k]", "y[j]".
        disturbance_inputs : sequence of str or int, optional
            Default () (no disturbance input).
        actuator_inputs : sequence of str or int, optional
            Default: every input that is not a disturbance input.
        error_outputs : sequence of str or int, optional
            Default: every output.

        Returns
        -------
        Plant
            ``source == "modal"``, continuous (ac, bc kept).

        Examples
        --------
        >>> p = Plant.from_modal([0.0, 2 * np.pi * 100.0], [0.0, 0.02], [[1.0, 0.5]], [[1.0, 0.3]],
        ...                      fs_hz=5_000.0, output="acc")
        >>> p.n_blocks, p.block_f_hz.round(1).tolist()
        (2, [0.0, 100.0])
        """
        fs = _positive_finite(fs_hz, "fs_hz")
        w = _real_array(omega_rad_s, "omega_rad_s", ndim=1)
        n = w.shape[0]
        if n < 1:
            raise ValueError("omega_rad_s: at least one mode is needed")
        if np.any(w < 0):
            raise ValueError(f"omega_rad_s: natural frequencies must be >= 0, got {w[w < 0][:3].tolist()}")
        z = np.asarray(zeta, dtype=float)
        if z.ndim == 0:
            z = np.full(n, float(z))
        z = _real_array(z, "zeta", ndim=1)
        if z.shape != (n,):
            raise ValueError(f"zeta: expected a scalar or shape ({n},), got {z.shape}")
        pin = _real_array(phi_in, "phi_in", ndim=2)
        pout = _real_array(phi_out, "phi_out", ndim=2)
        if pin.shape[1] != n or pin.shape[0] < 1:
            raise ValueError(f"phi_in: expected shape (n_in, n_modes={n}), got {pin.shape}")
        if pout.shape[1] != n or pout.shape[0] < 1:
            raise ValueError(f"phi_out: expected shape (n_out, n_modes={n}), got {pout.shape}")
        nin, nout = pin.shape[0], pout.shape[0]
        kinds = [output] * nout if isinstance(output, str) else list(output)
        if len(kinds) != nout:
            raise ValueError(f"output: expected one kind or {nout} kinds (one per output), got {len(kinds)}")
        for kd in kinds:
            _check_kind(kd, "output")
        blocks = np.array([zoh_mode(wi, zi, 1.0 / fs) for wi, zi in zip(w, z)], dtype=float)  # (n, 6)
        b = np.stack([blocks[None, :, 4] * pin, blocks[None, :, 5] * pin], axis=1)
        c = np.zeros((nout, 2, n))
        d = np.zeros((nout, nin))
        for j, kd in enumerate(kinds):
            if kd == "disp":
                c[j, 0] = pout[j]
            elif kd == "vel":
                c[j, 1] = pout[j]
            else:
                c[j, 0], c[j, 1], d[j] = -pout[j] * w * w, -2.0 * pout[j] * z * w, pout[j] @ pin.T
        inames = tuple(f"u[{k}]" for k in range(nin)) if input_names is None else tuple(input_names)
        onames = tuple(f"y[{j}]" for j in range(nout)) if output_names is None else tuple(output_names)
        dist, act = _default_actuators(disturbance_inputs, actuator_inputs, inames, nin)
        return cls(fs_hz=fs, a=np.ascontiguousarray(blocks[:, :4].T), b=b, c=c, d=d,
                   input_names=inames, output_names=onames, disturbance_inputs=dist, actuator_inputs=act,
                   error_outputs=tuple(range(nout)) if error_outputs is None else error_outputs,
                   ac=np.array([np.zeros(n), np.ones(n), -w * w, -2.0 * z * w]),
                   bc=np.stack([np.zeros_like(pin), pin], axis=1),
                   block_f_hz=w / (2.0 * np.pi), block_zeta=z, source="modal")

    @classmethod
    def from_statespace(cls, sys, fs_hz=None, disturbance_inputs=(), actuator_inputs=None, error_outputs=None,
                        input_names=None, output_names=None) -> "Plant":
        """A plant from a python-control or scipy.signal LTI system.

        ``sys`` may be a python-control ``StateSpace`` or ``TransferFunction``, or a scipy.signal
        ``lti``/``dlti`` (StateSpace, TransferFunction or ZerosPolesGain form). A transfer function
        is realised entry by entry (controllable canonical form, then stacked), so a MIMO transfer
        function needs no slycot. The state matrix is brought to real 2x2 blocks by an
        eigen-decomposition (after diagonal balancing): a complex pair sigma +- j w with eigenvector
        vr + j vi becomes the block [[sigma, w], [-w, sigma]] in the basis [vr, vi]; real eigenvalues
        are paired two by two into diagonal blocks, an odd one with a padding state that has
        a = b = c = 0. A continuous system is then discretised exactly per block (the matrix
        exponential of [[Ac T, I T], [0, 0]] gives A_d and the ZOH input integral); a discrete one
        is used as it is.

        Parameters
        ----------
        sys : control.StateSpace, control.TransferFunction, scipy.signal.lti or scipy.signal.dlti
            The plant. Continuous if its dt is 0 (python-control) or it is an ``lti``; discrete if dt
            is a positive number, or True (then ``fs_hz`` gives the rate).
        fs_hz : float, optional
            Sample rate [Hz]: required for a continuous system; for a discrete one None (use 1/dt) or
            equal to 1/dt (within 1e-9 relative).
        disturbance_inputs : sequence of str or int, optional
            Default () (no disturbance input).
        actuator_inputs : sequence of str or int, optional
            Default: every input that is not a disturbance input.
        error_outputs : sequence of str or int, optional
            Default: every output.
        input_names, output_names : sequence of str, optional
            Default: the system's labels (python-control), else "u[k]", "y[j]".

        Returns
        -------
        Plant
            ``source`` "statespace", "transferfunction", "lti" or "dlti"; continuous (ac, bc kept)
            for a continuous system, discrete-only otherwise.

        Raises
        ------
        ValueError
            If the state matrix is defective (a repeated eigenvalue without a full set of
            eigenvectors: eigenvector condition number > 1e10 or relative reconstruction error
            > 1e-8), e.g. a double integrator given as a state space: give rigid-body modes to
            :meth:`from_modal` instead. A repeated but non-defective pole (identical decoupled modes)
            is accepted. Also for a wrong type, a missing or contradictory fs_hz, and bad roles.

        Notes
        -----
        An unstable system is accepted (it is a valid LTI plant); the closed loop's stability check
        is where an adaptive loop around it is refused.

        Examples
        --------
        >>> import control
        >>> w = 2 * np.pi * 500.0
        >>> sys = control.ss([[0, 1], [-w**2, -0.04 * w]], [[0, 0], [1, 2]], [[1, 0]], [[0, 0]])
        >>> p = Plant.from_statespace(sys, fs_hz=20_000, disturbance_inputs=[0], actuator_inputs=[1],
        ...                           error_outputs=[0])
        >>> p.n_blocks, round(float(p.block_f_hz[0]), 6), round(float(p.block_zeta[0]), 6)
        (1, 500.0, 0.02)
        """
        A, B, C, D, dt, source, inames0, onames0 = _read_system(sys)
        if dt == 0:
            if fs_hz is None:
                raise ValueError("fs_hz: required for a continuous-time sys (the ZOH sample rate, Hz)")
            fs = _positive_finite(fs_hz, "fs_hz")
        elif dt is True:
            if fs_hz is None:
                raise ValueError("fs_hz: required for a discrete sys with an unspecified sample time (dt=True)")
            fs = _positive_finite(fs_hz, "fs_hz")
        else:
            fs_dt = 1.0 / float(dt)
            if fs_hz is None:
                fs = fs_dt
            else:
                fs = _positive_finite(fs_hz, "fs_hz")
                if abs(fs - fs_dt) > 1e-9 * fs_dt:
                    raise ValueError(f"fs_hz: {fs} Hz disagrees with the discrete sys's dt = {dt} s "
                                     f"(1/dt = {fs_dt} Hz); give fs_hz=None or 1/dt")
        n_in, n_out = B.shape[1], C.shape[0]
        inames = tuple(input_names) if input_names is not None else inames0
        onames = tuple(output_names) if output_names is not None else onames0
        blk, bb, cc, kind, lam = _block_form(A, B, C, discrete=dt != 0)
        nb = blk.shape[1]
        T = 1.0 / fs
        dist, act = _default_actuators(disturbance_inputs, actuator_inputs, inames, n_in)
        err = tuple(range(n_out)) if error_outputs is None else error_outputs
        pad = kind == 2
        if dt == 0:
            ac = blk.copy()
            ac[3, pad] = _PAD_POLE_FS * fs
            aug = np.zeros((nb, 4, 4))
            aug[:, 0, 0], aug[:, 0, 1], aug[:, 1, 0], aug[:, 1, 1] = ac
            aug[:, 0, 2] = aug[:, 1, 3] = 1.0
            e = expm(aug * T)
            a = np.array([e[:, 0, 0], e[:, 0, 1], e[:, 1, 0], e[:, 1, 1]])
            gam = e[:, :2, 2:]  # (nb, 2, 2) ZOH input integral
            b = np.einsum("irs,ksi->kri", gam, bb)
            a[3, pad] = 0.0
            b[:, 1, pad] = 0.0
            s = lam
            extra = dict(ac=ac, bc=bb)
        else:
            a = blk
            b = bb
            with np.errstate(divide="ignore"):
                s = np.log(lam.astype(complex)) * fs
            extra = {}
        fhz = np.where(kind == 0, np.abs(s) / (2 * np.pi), 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            zt = np.where(kind == 0, -s.real / np.where(np.abs(s) > 0, np.abs(s), 1.0), 0.0)
        return cls(fs_hz=fs, a=a, b=b, c=cc, d=D, input_names=inames, output_names=onames,
                   disturbance_inputs=dist, actuator_inputs=act, error_outputs=err,
                   block_f_hz=fhz, block_zeta=zt, source=source, **extra)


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


def _index(name, names, n, what) -> int:
    if isinstance(name, (bool, np.bool_)):
        raise ValueError(f"{what} must be a name or an index, got {name!r}")
    if isinstance(name, (int, np.integer)):
        if 0 <= int(name) < n:
            return int(name)
        raise ValueError(f"{what} index {int(name)} out of range 0..{n - 1}")
    if isinstance(name, str) and name in names:
        return names.index(name)
    raise ValueError(f"unknown {what} {name!r}; expected one of {list(names)} or an index 0..{n - 1}")


def _names(names, n, param) -> tuple:
    try:
        t = tuple(names)
    except TypeError:
        raise ValueError(f"{param}: expected a sequence of {n} str, got {names!r}") from None
    if len(t) != n or not all(isinstance(s, str) and s for s in t):
        raise ValueError(f"{param}: expected {n} non-empty str, got {t!r}")
    if len(set(t)) != n:
        raise ValueError(f"{param}: names must be unique, got {t!r}")
    return t


def _positive_finite(x, param) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{param}: expected a positive finite number, got {x!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{param}: expected a positive finite number, got {x!r}")
    return v


def _int_at_least(x, param, lo) -> int:
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) or x < lo:
        raise ValueError(f"{param}: expected an int >= {lo}, got {x!r}")
    return int(x)


def _real_array(x, param, ndim) -> np.ndarray:
    try:
        arr = np.asarray(x)
    except Exception:  # noqa: BLE001 - anything numpy cannot take
        raise ValueError(f"{param}: expected a real {ndim}-D array") from None
    if np.iscomplexobj(arr):
        raise ValueError(f"{param}: expected real numbers, got complex")
    try:
        arr = np.ascontiguousarray(arr, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{param}: expected a real {ndim}-D array of numbers") from None
    if arr.ndim != ndim:
        raise ValueError(f"{param}: expected a {ndim}-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{param}: contains NaN or inf")
    return arr


def _check_kind(kind, param):
    if kind not in _KINDS:
        raise ValueError(f"{param}: output kind must be one of {list(_KINDS)}, got {kind!r}")


def _default_actuators(dist, act, inames, n_in):
    """Roles with the default actuators (every input that is not a disturbance input)."""
    dist = () if dist is None else dist
    if act is None:
        names = _names(inames, n_in, "input_names")
        d_idx = Plant._resolve(dist, "disturbance_inputs", names, n_in, "input")
        act = tuple(k for k in range(n_in) if k not in d_idx)
    return dist, act


def _read_system(sys):
    """(A, B, C, D, dt, source, input_names, output_names) of a python-control or scipy system.

    dt is 0 for continuous, True for discrete with unspecified period, else the period [s]."""
    import scipy.signal as sig

    try:
        import control
    except ImportError:  # pragma: no cover - python-control is a dependency of the project
        control = None
    if control is not None and isinstance(sys, control.TransferFunction):
        A, B, C, D = _realise_tf(sys.num_list if hasattr(sys, "num_list") else sys.num,
                                 sys.den_list if hasattr(sys, "den_list") else sys.den)
        dt, source = sys.dt, "transferfunction"
        inames, onames = tuple(sys.input_labels), tuple(sys.output_labels)
    elif control is not None and isinstance(sys, control.StateSpace):
        A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
        dt, source = sys.dt, "statespace"
        inames, onames = tuple(sys.input_labels), tuple(sys.output_labels)
    elif isinstance(sys, (sig.lti, sig.dlti)):
        try:
            ss = sys.to_ss()
        except ValueError as exc:
            raise ValueError(f"sys: cannot realise the scipy system as a state space: {exc}") from None
        A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (ss.A, ss.B, ss.C, ss.D))
        if isinstance(sys, sig.lti):
            dt, source = 0, "lti"
        else:
            dt, source = sys.dt, "dlti"
        if A.size == 0:
            A = np.zeros((0, 0))
            B = np.zeros((0, D.shape[1]))
            C = np.zeros((D.shape[0], 0))
        inames = tuple(f"u[{k}]" for k in range(B.shape[1]))
        onames = tuple(f"y[{j}]" for j in range(C.shape[0]))
    else:
        raise ValueError("sys: expected a python-control StateSpace or TransferFunction or a scipy.signal "
                         f"lti/dlti, got {type(sys).__name__}")
    if dt is None:
        dt = 0  # python-control: unspecified timebase, treated as continuous
    if dt is not True:
        dt = float(dt)
        if not np.isfinite(dt) or dt < 0:
            raise ValueError(f"sys: sample time dt must be 0 (continuous) or > 0, got {dt}")
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(f"sys: inconsistent state-space shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}")
    for nm, m in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(m)):
            raise ValueError(f"sys: {nm} contains NaN or inf")
    return A, B, C, D, dt, source, inames, onames


def _realise_tf(num, den):
    """Stack a controllable-canonical realisation of each SISO entry of a (MIMO) transfer function."""
    from scipy.signal import tf2ss

    n_out, n_in = len(num), len(num[0])
    As, Bs, Cs = [], [], []
    D = np.zeros((n_out, n_in))
    for o in range(n_out):
        for k in range(n_in):
            nm = np.atleast_1d(np.asarray(num[o][k], dtype=float))
            dn = np.atleast_1d(np.asarray(den[o][k], dtype=float))
            if np.all(nm == 0):
                continue
            nm = np.trim_zeros(nm, "f")
            dn = np.trim_zeros(dn, "f")
            if dn.size == 0:
                raise ValueError(f"sys: transfer function entry ({o}, {k}) has a zero denominator")
            if nm.size > dn.size:
                raise ValueError(f"sys: transfer function entry ({o}, {k}) is improper (numerator degree "
                                 f"{nm.size - 1} > denominator degree {dn.size - 1})")
            a, b, c, d = tf2ss(nm, dn)
            D[o, k] = float(np.atleast_2d(d)[0, 0])
            if a.size == 0:
                continue
            bk = np.zeros((a.shape[0], n_in))
            bk[:, k] = b[:, 0]
            co = np.zeros((n_out, a.shape[0]))
            co[o] = c[0]
            As.append(a)
            Bs.append(bk)
            Cs.append(co)
    if not As:
        return np.zeros((0, 0)), np.zeros((0, n_in)), np.zeros((n_out, 0)), D
    from scipy.linalg import block_diag

    return block_diag(*As), np.vstack(Bs), np.hstack(Cs), D


def _block_form(A, B, C, discrete=False):
    """Real 2x2 block-diagonal form of (A, B, C).

    Returns (blk (4, nb), bb (n_in, 2, nb), cc (n_out, 2, nb), kind (nb,) 0 complex pair / 1 two real
    eigenvalues / 2 one real eigenvalue and a padding state, lam (nb,) complex: the block's
    eigenvalue with positive imaginary part, or its first real one). Complex pairs come first, ordered
    by natural frequency (|lam|, or |log lam| when ``discrete``), then the real eigenvalues by value;
    the padding state, if any, is the last state."""
    n = A.shape[0]
    n_in, n_out = B.shape[1], C.shape[0]
    if n == 0:
        return np.zeros((4, 0)), np.zeros((n_in, 2, 0)), np.zeros((n_out, 2, 0)), np.zeros(0, int), np.zeros(0, complex)
    from scipy.linalg import eig, inv

    Ab, (scale, _) = matrix_balance(A, permute=False, separate=True)  # Ab = D^-1 A D, D = diag(scale)
    lam, V = eig(Ab, check_finite=False)
    cpx = np.nonzero(lam.imag > 0)[0]
    real = np.nonzero(lam.imag == 0)[0]
    if 2 * cpx.size + real.size != n:  # pragma: no cover - LAPACK returns exact conjugate pairs
        raise ValueError("sys: the eigenvalues of A do not come in conjugate pairs")
    wn = np.abs(np.log(lam[cpx])) if discrete else np.abs(lam[cpx])
    cpx = cpx[np.lexsort((lam[cpx].imag, wn))]
    real = real[np.argsort(lam[real].real, kind="stable")]
    m, r = cpx.size, real.size
    nb = m + (r + 1) // 2
    # the basis of the block states: [vr_1, vi_1, ..., vr_m, vi_m, v_real_1, ..., v_real_r]; the
    # padding state (r odd) is state 2 nb - 1 = n, outside the basis
    Vc = V[:, cpx] / np.linalg.norm(V[:, cpx], axis=0)
    Tb = np.empty((n, n))
    Tb[:, 0:2 * m:2], Tb[:, 1:2 * m:2] = Vc.real, Vc.imag
    Tb[:, 2 * m:] = V[:, real].real
    sig_, w_, lr = lam[cpx].real, lam[cpx].imag, lam[real].real
    lr_pad = np.concatenate([lr, [0.0]]) if r % 2 else lr
    blk = np.zeros((4, nb))
    blk[0, :m], blk[1, :m], blk[2, :m], blk[3, :m] = sig_, w_, -w_, sig_
    blk[0, m:], blk[3, m:] = lr_pad[0::2], lr_pad[1::2]
    kind = np.zeros(nb, dtype=int)
    kind[m:] = 1
    if r % 2:
        kind[-1] = 2
    lams = np.concatenate([lam[cpx], lam[real][0::2]])
    # Tb J (J the block-diagonal matrix of the blocks), column by column
    TJ = np.empty_like(Tb)
    TJ[:, 0:2 * m:2] = sig_ * Vc.real - w_ * Vc.imag
    TJ[:, 1:2 * m:2] = w_ * Vc.real + sig_ * Vc.imag
    TJ[:, 2 * m:] = Tb[:, 2 * m:] * lr
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # an ill-conditioned basis is reported below as defective
        try:
            Tinv = inv(Tb, check_finite=False)
        except np.linalg.LinAlgError:
            Tinv = np.full_like(Tb, np.inf)
        cond = np.linalg.norm(Tb, 1) * np.linalg.norm(Tinv, 1)
        resid = np.linalg.norm(TJ @ Tinv - Ab) / max(np.linalg.norm(Ab), np.finfo(float).tiny)
    if not (cond <= DEFECTIVE_COND) or not (resid <= DEFECTIVE_RESIDUAL):
        raise ValueError(
            "sys: the state matrix A is defective (a repeated eigenvalue without a full set of independent "
            f"eigenvectors, i.e. a Jordan block: eigenvector condition number {cond:.3g} (limit "
            f"{DEFECTIVE_COND:.0e}), relative reconstruction error {resid:.3g} (limit {DEFECTIVE_RESIDUAL:.0e})), "
            "so it has no modal form of real 2x2 blocks. A double integrator or other rigid-body mode: give it as "
            "modal data with Plant.from_modal (omega_rad_s = 0); otherwise realise the plant without the "
            "repeated (Jordan) pole.")
    bs = np.zeros((2 * nb, n_in))
    bs[:n] = Tinv @ (B / scale[:, None])
    cs = np.zeros((n_out, 2 * nb))
    cs[:, :n] = (C * scale[None, :]) @ Tb
    bb = np.ascontiguousarray(bs.reshape(nb, 2, n_in).transpose(2, 1, 0))
    cc = np.ascontiguousarray(cs.reshape(n_out, nb, 2).transpose(0, 2, 1))
    return blk, bb, cc, kind, lams
