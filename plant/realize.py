"""Realising a :class:`plant.loop.Plant`: from the rotor's discrete modal plant, modal data or a
python-control / scipy.signal system to discrete real 2x2 blocks.

:class:`PlantConstructors` holds the classmethods ``from_discrete_modal``, ``from_modal`` and
``from_statespace``; :class:`plant.loop.Plant` inherits them (``cls`` is Plant). The machinery they
call works on arrays: reading a system (:func:`_read_system`, :func:`_realise_tf`), the
eigen-decomposition to real 2x2 blocks with the defective check (:mod:`plant.blockform`), and the
exact per-block ZOH discretisation (:func:`_zoh_blocks`). This module does not import
:mod:`plant.loop`.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from plant._validate import _check_kind, _default_actuators, _index, _names, _real_array
from plant.blockform import DEFECTIVE_COND, DEFECTIVE_RESIDUAL, block_form as _block_form  # noqa: F401
from plant.checks import CHECK
from plant.discrete import DiscreteModalPlant, zoh_mode
from plant.errors import PlantInputError, PlantTypeError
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
            raise PlantTypeError(f"dp: expected a plant.discrete.DiscreteModalPlant, got {type(dp).__name__}",
                                 parameter="dp")
        if output is not None and outputs is not None:
            raise PlantInputError("outputs: give one kind for all outputs (output) or a list of "
                             "(output, kind) pairs (outputs), not both", parameter="outputs")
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
                        raise PlantInputError(f"outputs: {exc}".replace("outputs: output: ", "outputs: "),
                                              parameter="outputs") from None
            except (TypeError, ValueError) as exc:
                if isinstance(exc, ValueError) and str(exc).startswith("outputs"):
                    raise
                raise PlantInputError(f"outputs: expected a sequence of (output, kind) pairs, got {outputs!r}",
                                      parameter="outputs") from None
            if not picks:
                raise PlantInputError("outputs: at least one (output, kind) pair is needed", parameter="outputs")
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
            Sample rate [Hz], 1 Hz to 10 MHz (:data:`plant.checks.FS_HZ_RANGE`).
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
        fs = CHECK.rate_hz(fs_hz, "fs_hz")
        w = _real_array(omega_rad_s, "omega_rad_s", ndim=1)
        n = w.shape[0]
        if n < 1:
            raise PlantInputError("omega_rad_s: at least one mode is needed", parameter="omega_rad_s")
        if np.any(w < 0):
            raise PlantInputError(f"omega_rad_s: natural frequencies must be >= 0, got {w[w < 0][:3].tolist()}",
                                  parameter="omega_rad_s")
        z = np.asarray(zeta, dtype=float)
        if z.ndim == 0:
            z = np.full(n, float(z))
        z = _real_array(z, "zeta", ndim=1)
        if z.shape != (n,):
            raise PlantInputError(f"zeta: expected a scalar or shape ({n},), got {z.shape}", parameter="zeta")
        pin = _real_array(phi_in, "phi_in", ndim=2)
        pout = _real_array(phi_out, "phi_out", ndim=2)
        if pin.shape[1] != n or pin.shape[0] < 1:
            raise PlantInputError(f"phi_in: expected shape (n_in, n_modes={n}), got {pin.shape}", parameter="phi_in")
        if pout.shape[1] != n or pout.shape[0] < 1:
            raise PlantInputError(f"phi_out: expected shape (n_out, n_modes={n}), got {pout.shape}",
                                  parameter="phi_out")
        nin, nout = pin.shape[0], pout.shape[0]
        kinds = [output] * nout if isinstance(output, str) else list(output)
        if len(kinds) != nout:
            raise PlantInputError(f"output: expected one kind or {nout} kinds (one per output), got {len(kinds)}",
                                  parameter="output")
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
        inames = tuple(f"u[{k}]" for k in range(nin)) if input_names is None else _names(input_names, nin,
                                                                                          "input_names")
        onames = tuple(f"y[{j}]" for j in range(nout)) if output_names is None else _names(output_names, nout,
                                                                                           "output_names")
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
            Sample rate [Hz], 1 Hz to 10 MHz: required for a continuous system; for a discrete one None
            (use 1/dt) or equal to 1/dt (within 1e-9 relative).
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
        plant.errors.PlantInputError (a ValueError; ``avc.InputError`` through ``avc.Plant``)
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
        inames = _names(input_names, n_in, "input_names") if input_names is not None else inames0
        onames = _names(output_names, n_out, "output_names") if output_names is not None else onames0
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
            raise PlantInputError("fs_hz: required for a continuous-time sys (the ZOH sample rate, Hz)",
                                  parameter="fs_hz")
        fs = CHECK.rate_hz(fs_hz, "fs_hz")
    elif dt is True:
        if fs_hz is None:
            raise PlantInputError("fs_hz: required for a discrete sys with an unspecified sample time (dt=True)",
                                  parameter="fs_hz")
        fs = CHECK.rate_hz(fs_hz, "fs_hz")
    else:
        fs_dt = 1.0 / float(dt)
        if fs_hz is None:
            fs = fs_dt
        else:
            fs = CHECK.rate_hz(fs_hz, "fs_hz")
            if abs(fs - fs_dt) > 1e-9 * fs_dt:
                raise PlantInputError(f"fs_hz: {fs} Hz disagrees with the discrete sys's dt = {dt} s "
                                 f"(1/dt = {fs_dt} Hz); give fs_hz=None or 1/dt", parameter="fs_hz")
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
            raise PlantInputError(f"sys: cannot realise the scipy system as a state space: {exc}",
                                  parameter="sys") from None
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
        raise PlantTypeError("sys: expected a python-control StateSpace or TransferFunction or a scipy.signal "
                         f"lti/dlti, got {type(sys).__name__}", parameter="sys")
    if dt is None:
        dt = 0  # python-control: unspecified timebase, treated as continuous
    if dt is not True:
        dt = float(dt)
        if not np.isfinite(dt) or dt < 0:
            raise PlantInputError(f"sys: sample time dt must be 0 (continuous) or > 0, got {dt}", parameter="sys")
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise PlantInputError(f"sys: inconsistent state-space shapes A {A.shape}, B {B.shape}, C {C.shape}, D {D.shape}", parameter="sys")
    for nm, m in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(m)):
            raise PlantInputError(f"sys: {nm} contains NaN or inf", parameter="sys")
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
                raise PlantInputError(f"sys: transfer function entry ({o}, {k}) has a zero denominator",
                                      parameter="sys")
            if nm.size > dn.size:
                raise PlantInputError(f"sys: transfer function entry ({o}, {k}) is improper (numerator degree "
                                 f"{nm.size - 1} > denominator degree {dn.size - 1})", parameter="sys")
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
