"""Realising a :class:`plant.loop.Plant`: from the rotor's discrete modal plant, modal data or a
python-control / scipy.signal system to discrete real 2x2 blocks.

:class:`PlantConstructors` holds the classmethods ``from_discrete_modal``, ``from_modal`` and
``from_statespace``; :class:`plant.loop.Plant` inherits them (``cls`` is Plant). The machinery they
call works on arrays: reading a system (:func:`_read_system`, :func:`_realise_tf`), the
eigen-decomposition to real 2x2 blocks with the defective check (:func:`_block_form`), and the
exact per-block ZOH discretisation (:func:`_zoh_blocks`). This module does not import
:mod:`plant.loop`.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import expm, matrix_balance

from plant._validate import _check_kind, _default_actuators, _index, _positive_finite, _real_array
from plant.discrete import DiscreteModalPlant, zoh_mode

#: eigenvector-basis condition number above which a state matrix counts as defective
DEFECTIVE_COND = 1e10
#: relative reconstruction error of A from its eigen-decomposition above which A counts as defective
DEFECTIVE_RESIDUAL = 1e-8
# a padding state's continuous pole [in units of fs, rad/s]: exp(-1000) is exactly 0.0 in float64
_PAD_POLE_FS = -1000.0


class PlantConstructors:
    """The constructors of :class:`plant.loop.Plant` (a mixin without state; ``cls`` is the Plant class)."""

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
        >>> from plant.loop import Plant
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
        >>> from plant.loop import Plant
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
        >>> from plant.loop import Plant
        >>> import control
        >>> w = 2 * np.pi * 500.0
        >>> sys = control.ss([[0, 1], [-w**2, -0.04 * w]], [[0, 0], [1, 2]], [[1, 0]], [[0, 0]])
        >>> p = Plant.from_statespace(sys, fs_hz=20_000, disturbance_inputs=[0], actuator_inputs=[1],
        ...                           error_outputs=[0])
        >>> p.n_blocks, round(float(p.block_f_hz[0]), 6), round(float(p.block_zeta[0]), 6)
        (1, 500.0, 0.02)
        """
        A, B, C, D, dt, source, inames0, onames0 = _read_system(sys)
        fs = _sample_rate_hz(dt, fs_hz)
        n_in, n_out = B.shape[1], C.shape[0]
        inames = tuple(input_names) if input_names is not None else inames0
        onames = tuple(output_names) if output_names is not None else onames0
        blk, bb, cc, kind, lam = _block_form(A, B, C, discrete=dt != 0)
        dist, act = _default_actuators(disturbance_inputs, actuator_inputs, inames, n_in)
        err = tuple(range(n_out)) if error_outputs is None else error_outputs
        pad = kind == 2
        if dt == 0:
            a, b, ac = _zoh_blocks(blk, bb, pad, fs)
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


def _zoh_blocks(blk, bb, pad, fs):
    """Exact ZOH per block: (a (4, nb), b (n_in, 2, nb), ac (4, nb)) of continuous blocks ``blk``, ``bb``.

    The expm of [[Ac T, I T], [0, 0]] (T = 1 / fs) gives A_d (top left) and the ZOH input integral
    (top right). Padding blocks (``pad`` true) get the placeholder pole ``_PAD_POLE_FS * fs`` in ac and
    a = b = 0."""
    nb = blk.shape[1]
    T = 1.0 / fs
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
    return a, b, ac


def _sample_rate_hz(dt, fs_hz):
    """The plant's sample rate [Hz] from a system's dt (0, True or a period [s], see _read_system) and fs_hz."""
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
    return fs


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
    the padding state, if any, is the last state.

    The states that A couples (the weakly connected components of its sparsity graph) are decomposed
    apart: a modal model (per mode [q, q'], in any state order) costs one 2x2 eigenproblem per mode
    instead of a dense eigen-decomposition, inverse and reconstruction of the whole A, cubic in the
    state count. A dense A is one component, decomposed as a whole."""
    n = A.shape[0]
    n_in, n_out = B.shape[1], C.shape[0]
    if n == 0:
        return np.zeros((4, 0)), np.zeros((n_in, 2, 0)), np.zeros((n_out, 2, 0)), np.zeros(0, int), np.zeros(0, complex)
    comps = _coupled_components(A)
    sizes = np.array([len(c) for c in comps])
    parts = []
    for k in np.unique(sizes):   # the components of one size decomposed together (stacked LAPACK calls)
        idx = np.stack([comps[i] for i in np.nonzero(sizes == k)[0]])          # (g, k)
        parts.append(_component_modes(A[idx[:, :, None], idx[:, None, :]], B[idx], np.moveaxis(C[:, idx], 1, 0)))
    lam_c = np.concatenate([p[0] for p in parts])
    b_c = np.concatenate([p[1] for p in parts], axis=0)     # (m, 2, n_in): the rows of [vr, vi]
    c_c = np.concatenate([p[2] for p in parts], axis=0)     # (m, n_out, 2)
    lam_r = np.concatenate([p[3] for p in parts])
    b_r = np.concatenate([p[4] for p in parts], axis=0)     # (r, n_in)
    c_r = np.concatenate([p[5] for p in parts], axis=0)     # (r, n_out)
    wn = np.abs(np.log(lam_c)) if discrete else np.abs(lam_c)
    oc = np.lexsort((lam_c.imag, wn))
    orr = np.argsort(lam_r.real, kind="stable")
    lam_c, b_c, c_c = lam_c[oc], b_c[oc], c_c[oc]
    lam_r, b_r, c_r = lam_r[orr], b_r[orr], c_r[orr]
    m, r = lam_c.size, lam_r.size
    nb = m + (r + 1) // 2
    sig_, w_, lr = lam_c.real, lam_c.imag, lam_r.real
    lr_pad = np.concatenate([lr, [0.0]]) if r % 2 else lr
    blk = np.zeros((4, nb))
    blk[0, :m], blk[1, :m], blk[2, :m], blk[3, :m] = sig_, w_, -w_, sig_
    blk[0, m:], blk[3, m:] = lr_pad[0::2], lr_pad[1::2]
    kind = np.zeros(nb, dtype=int)
    kind[m:] = 1
    if r % 2:
        kind[-1] = 2
    lams = np.concatenate([lam_c, lam_r[0::2]])
    # state order: [vr_1, vi_1, ..., vr_m, vi_m, v_real_1, ..., v_real_r, padding]
    bs = np.zeros((2 * nb, n_in))
    bs[:2 * m] = b_c.reshape(2 * m, n_in)
    bs[2 * m:2 * m + r] = b_r
    cs = np.zeros((n_out, 2 * nb))
    cs[:, :2 * m] = c_c.transpose(1, 0, 2).reshape(n_out, 2 * m)
    cs[:, 2 * m:2 * m + r] = c_r.T
    bb = np.ascontiguousarray(bs.reshape(nb, 2, n_in).transpose(2, 1, 0))
    cc = np.ascontiguousarray(cs.reshape(n_out, nb, 2).transpose(0, 2, 1))
    return blk, bb, cc, kind, lams


def _coupled_components(A) -> list:
    """The index sets of the states A couples: the weakly connected components of its nonzero pattern."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n_comp, label = connected_components(csr_matrix(A != 0), directed=True, connection="weak")
    if n_comp == 1:
        return [np.arange(A.shape[0])]
    order = np.argsort(label, kind="stable")
    return np.split(order, np.cumsum(np.bincount(label, minlength=n_comp))[:-1])


def _component_modes(A, B, C):
    """The modes of g coupled sets of k states each, every mode in the real basis of its eigenvector.

    ``A`` (g, k, k), ``B`` (g, k, n_in), ``C`` (g, n_out, k). Returns (lam_c (m,), b_c (m, 2, n_in),
    c_c (m, n_out, 2), lam_r (r,), b_r (r, n_in), c_r (r, n_out)): the complex eigenvalues with positive
    imaginary part, the input rows and output columns of their [vr, vi] basis (vr + j vi the unit
    eigenvector; the block [[sigma, w], [-w, sigma]]), then the same of the real eigenvalues. Each set
    is balanced first (diagonal scaling). Raises ValueError if a set's A is defective (see
    DEFECTIVE_COND and DEFECTIVE_RESIDUAL)."""
    g, k, _ = A.shape
    n_in, n_out = B.shape[2], C.shape[1]
    Ab = np.empty_like(A)
    scale = np.empty((g, k))
    for i in range(g):
        Ab[i], (scale[i], _) = matrix_balance(A[i], permute=False, separate=True)  # Ab = D^-1 A D
    lam, V = np.linalg.eig(Ab)
    lam, V = lam.astype(complex), V.astype(complex)
    is_c, is_r = lam.imag > 0, lam.imag == 0
    if np.any(2 * is_c.sum(axis=1) + is_r.sum(axis=1) != k):  # pragma: no cover - LAPACK returns exact pairs
        raise ValueError("sys: the eigenvalues of A do not come in conjugate pairs")
    # per set, the columns of its basis: complex pairs first (vr, vi), then the real eigenvectors
    order = np.argsort(~is_c + 2 * ~(is_c | is_r), axis=1, kind="stable")   # complex, real, conjugates
    lam = np.take_along_axis(lam, order, axis=1)
    V = np.take_along_axis(V, order[:, None, :], axis=2)
    m = int(is_c.sum(axis=1)[0]) if g else 0
    if np.any(is_c.sum(axis=1) != m):     # sets of one size but with different numbers of complex pairs
        sets = [np.nonzero(is_c.sum(axis=1) == mm)[0] for mm in np.unique(is_c.sum(axis=1))]
        parts = [_component_modes(A[s], B[s], C[s]) for s in sets]
        return tuple(np.concatenate([p[q] for p in parts], axis=0) for q in range(6))
    Vc = V[:, :, :m] / np.linalg.norm(V[:, :, :m], axis=1, keepdims=True)
    Vr = V[:, :, m:k - m].real
    Tb = np.empty((g, k, k))
    Tb[:, :, 0:2 * m:2], Tb[:, :, 1:2 * m:2] = Vc.real, Vc.imag
    Tb[:, :, 2 * m:] = Vr
    sig_, w_, lr = lam[:, None, :m].real, lam[:, None, :m].imag, lam[:, None, m:k - m].real
    # Tb J (J the block-diagonal matrix of the blocks), column by column
    TJ = np.empty_like(Tb)
    TJ[:, :, 0:2 * m:2] = sig_ * Vc.real - w_ * Vc.imag
    TJ[:, :, 1:2 * m:2] = w_ * Vc.real + sig_ * Vc.imag
    TJ[:, :, 2 * m:] = Vr * lr
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # an ill-conditioned basis is reported below as defective
        try:
            Tinv = np.linalg.inv(Tb)
        except np.linalg.LinAlgError:
            Tinv = np.full_like(Tb, np.inf)
        cond = np.linalg.norm(Tb, 1, axis=(1, 2)) * np.linalg.norm(Tinv, 1, axis=(1, 2))
        resid = (np.linalg.norm(TJ @ Tinv - Ab, axis=(1, 2))
                 / np.maximum(np.linalg.norm(Ab, axis=(1, 2)), np.finfo(float).tiny))
    bad = ~(cond <= DEFECTIVE_COND) | ~(resid <= DEFECTIVE_RESIDUAL)
    if np.any(bad):
        i = int(np.nonzero(bad)[0][0])
        raise ValueError(
            "sys: the state matrix A is defective (a repeated eigenvalue without a full set of independent "
            f"eigenvectors, i.e. a Jordan block: eigenvector condition number {cond[i]:.3g} (limit "
            f"{DEFECTIVE_COND:.0e}), relative reconstruction error {resid[i]:.3g} (limit {DEFECTIVE_RESIDUAL:.0e})), "
            "so it has no modal form of real 2x2 blocks. A double integrator or other rigid-body mode: give it as "
            "modal data with Plant.from_modal (omega_rad_s = 0); otherwise realise the plant without the "
            "repeated (Jordan) pole.")
    bs = Tinv @ (B / scale[:, :, None])           # (g, k, n_in)
    cs = (C * scale[:, None, :]) @ Tb             # (g, n_out, k)
    b_c = bs[:, :2 * m].reshape(g * m, 2, n_in)
    c_c = cs[:, :, :2 * m].reshape(g, n_out, m, 2).transpose(0, 2, 1, 3).reshape(g * m, n_out, 2)
    b_r = bs[:, 2 * m:].reshape(-1, n_in)
    c_r = cs[:, :, 2 * m:].transpose(0, 2, 1).reshape(-1, n_out)
    return (lam[:, :m].ravel(), b_c, c_c, lam[:, m:k - m].ravel(), b_r, c_r)
