"""Exact zero-order-hold discretisation of a :class:`plant.modal.ModalPlant`.

Each mode ``q'' + 2 zeta omega q' + omega^2 q = b^T u`` is a 2x2 block with states ``[q, q']``.
With the input held constant over one sample period T (ZOH),

    [q, q'](n+1) = A_i [q, q'](n) + [g1_i, g2_i] * (b_i^T u(n))

where ``A_i = expm(A_c T)`` and ``[g1, g2] = int_0^T expm(A_c s) ds [0, 1]^T``. A rigid-body mode
(omega = 0, zeta = 0) is a double integrator: A = [[1, T], [0, 1]], g = [T^2/2, T].

Outputs, sampled at the same instants as the state:

* displacement of output j:  x_j(n) = c_j . q(n) + d_disp[j] . u(n)
  (``d_disp`` is zero unless modes are truncated, then it is the residual flexibility);
* acceleration of output j:  a_j(n) = c_j . (-Omega^2 q - 2 Z Omega q' + b u(n)), i.e. the continuous
  acceleration at the sample instant with the ZOH input u(n) already applied (direct feedthrough
  ``d_acc = c b``).

Units: SI (s, rad/s, m, m/s^2, N or N m); ``fs_hz`` in Hz at the edge.
Bad input raises ValueError (plant never imports avc; the avc layer turns it into InputError).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from plant.modal import ModalPlant
from plant.errors import PlantInputError

DEFAULT_FS_HZ = 20_000.0


@dataclass(frozen=True)
class DiscreteModalPlant:
    """A ZOH-discretised modal plant, laid out for a fast sample loop.

    Per kept mode i (all 1-D, contiguous, float64): ``a11, a12, a21, a22`` (state matrix),
    ``g1, g2`` (ZOH response to a unit modal force held over one sample).

    * ``b_in`` (n_in, n): modal participation of each input (b_modal transposed, contiguous).
    * ``c_disp`` (n_out, n) [m per modal unit], ``d_disp`` (n_out, n_in) [m/N]: displacement outputs.
    * ``c_acc_q`` = -c Omega^2, ``c_acc_qd`` = -2 c Z Omega (n_out, n), ``d_acc`` = c b (n_out, n_in):
      acceleration outputs [m/s^2].
    * ``n_dropped``: modes removed by truncation; ``cutoff_hz``: the truncation frequency (inf = none).

    Truncation keeps modes with f < cutoff and adds the residual flexibility
    ``sum_{dropped} c_i b_i^T / omega_i^2`` as a displacement feedthrough (static correction).
    The acceleration output uses the kept modes only: the dropped modes contribute
    ``-omega^2 c_i b_i^T/(omega_i^2 - omega^2 + ...)``, which is O((f/f_cut)^2) relative to their
    static term and needs u'' in the time domain, so it is left out (and the feedthrough ``d_acc``
    holds only the kept modes' ``c b``).
    """

    fs_hz: float
    a11: np.ndarray
    a12: np.ndarray
    a21: np.ndarray
    a22: np.ndarray
    g1: np.ndarray
    g2: np.ndarray
    b_in: np.ndarray
    c_disp: np.ndarray
    d_disp: np.ndarray
    c_acc_q: np.ndarray
    c_acc_qd: np.ndarray
    d_acc: np.ndarray
    omega_rad_s: np.ndarray
    zeta: np.ndarray
    input_names: tuple = ()
    output_names: tuple = ()
    n_dropped: int = 0
    cutoff_hz: float = float("inf")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.fs_hz

    @property
    def n_modes(self) -> int:
        return int(self.a11.shape[0])

    @property
    def n_in(self) -> int:
        return int(self.b_in.shape[0])

    @property
    def n_out(self) -> int:
        return int(self.c_disp.shape[0])

    def index_in(self, name) -> int:
        """Column index of an input given by name or index."""
        return _index(name, self.input_names, self.n_in, "input")

    def index_out(self, name) -> int:
        """Row index of an output given by name or index."""
        return _index(name, self.output_names, self.n_out, "output")

    def frequency_response(self, f_hz, output: str = "acc") -> np.ndarray:
        """Discrete FRF H(e^{j 2 pi f / fs}), shape (n_f, n_out, n_in), complex.

        ``output="disp"`` [m per input unit] or ``"acc"`` [m/s^2 per input unit].
        """
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        z = np.exp(1j * 2.0 * np.pi * f / self.fs_hz)[:, None]  # (n_f, 1)
        det = (z - self.a11) * (z - self.a22) - self.a12 * self.a21
        q = ((z - self.a22) * self.g1 + self.a12 * self.g2) / det  # (n_f, n)
        qd = (self.a21 * self.g1 + (z - self.a11) * self.g2) / det
        if output == "disp":
            h = np.einsum("om,fm,im->foi", self.c_disp, q, self.b_in) + self.d_disp[None]
        elif output == "acc":
            h = (np.einsum("om,fm,im->foi", self.c_acc_q, q, self.b_in)
                 + np.einsum("om,fm,im->foi", self.c_acc_qd, qd, self.b_in) + self.d_acc[None])
        else:
            raise PlantInputError(f"output: must be 'disp' or 'acc', got {output!r}", parameter="output")
        return h

    def state_space_matrices(self, output: str = "disp"):
        """(A, B, C, D) of the whole discrete model, states ordered [q_1..q_n, q'_1..q'_n]
        (the ordering of ``plant.modal.state_space``), for checks against scipy/python-control."""
        n = self.n_modes
        A = np.block([[np.diag(self.a11), np.diag(self.a12)], [np.diag(self.a21), np.diag(self.a22)]])
        B = np.vstack([self.g1[:, None] * self.b_in.T, self.g2[:, None] * self.b_in.T])
        if output == "disp":
            C = np.hstack([self.c_disp, np.zeros_like(self.c_disp)])
            D = self.d_disp.copy()
        else:
            C = np.hstack([self.c_acc_q, self.c_acc_qd])
            D = self.d_acc.copy()
        assert A.shape == (2 * n, 2 * n)
        return A, B, C, D


def _index(name, names, n, what) -> int:
    if isinstance(name, (int, np.integer)):
        if 0 <= int(name) < n:
            return int(name)
        raise PlantInputError(f"{what} index {name} out of range 0..{n - 1}", parameter="name")
    if name in names:
        return names.index(name)
    raise PlantInputError(f"unknown {what} {name!r}; expected one of {list(names)}", parameter="name")


def zoh_mode(omega_rad_s: float, zeta: float, dt_s: float):
    """Exact ZOH of one mode: returns (a11, a12, a21, a22, g1, g2) for a unit modal force."""
    if omega_rad_s == 0.0 and zeta == 0.0:
        return 1.0, dt_s, 0.0, 1.0, 0.5 * dt_s * dt_s, dt_s
    m = np.zeros((3, 3))
    m[0, 1] = 1.0
    m[1, 0] = -omega_rad_s ** 2
    m[1, 1] = -2.0 * zeta * omega_rad_s
    m[1, 2] = 1.0
    e = expm(m * dt_s)
    return e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]


def discretize(plant: ModalPlant, fs_hz: float = DEFAULT_FS_HZ, cutoff_hz: float | None = None,
               static_correction: bool = True) -> DiscreteModalPlant:
    """ZOH-discretise ``plant`` at ``fs_hz`` [Hz].

    ``cutoff_hz`` [Hz]: keep only the modes with natural frequency below it (None = keep all; at
    least two modes must stay, else ValueError);
    with ``static_correction`` the dropped modes' residual flexibility becomes a displacement
    feedthrough (see :class:`DiscreteModalPlant`).
    """
    fs_hz = float(fs_hz)
    if not np.isfinite(fs_hz) or fs_hz <= 0:
        raise PlantInputError(f"fs_hz: must be a positive finite number, got {fs_hz}", parameter="fs_hz")
    omega = np.asarray(plant.omega_rad_s, dtype=float)
    zeta = np.asarray(plant.zeta, dtype=float)
    b = np.asarray(plant.b_modal, dtype=float)
    c = np.asarray(plant.c_disp, dtype=float)
    n = omega.shape[0]
    if b.ndim != 2 or b.shape[0] != n:
        raise PlantInputError(f"b_modal: expected {n} rows (one per mode) instead of {b.shape[0] if b.ndim else 0}",
                              parameter="b_modal")
    if c.ndim != 2 or c.shape[1] != n:
        raise PlantInputError(f"c_disp: expected {n} columns (one per mode) instead of {c.shape[-1] if c.ndim else 0}",
                              parameter="c_disp")
    for nm, arr in (("omega_rad_s", omega), ("zeta", zeta), ("b_modal", b), ("c_disp", c)):
        if not np.all(np.isfinite(arr)):
            raise PlantInputError(f"{nm}: contains NaN or inf", parameter=nm)
    if cutoff_hz is None:
        keep = np.ones(n, dtype=bool)
        cut = float("inf")
    else:
        cut = float(cutoff_hz)
        if not cut > 0:
            raise PlantInputError(f"cutoff_hz: must be > 0, got {cutoff_hz}", parameter="cutoff_hz")
        keep = omega < 2.0 * np.pi * cut
        need = min(2, n)                    # a truncated plant keeps at least two modes
        if keep.sum() < need:
            f_need = np.sort(omega)[need - 1] / 2 / np.pi
            raise PlantInputError(f"cutoff_hz: {cut:g} Hz keeps {int(keep.sum())} mode(s), fewer than {need}; "
                             f"it must exceed {f_need:.4g} Hz", parameter="cutoff_hz")
    drop = ~keep
    d_disp = np.zeros((c.shape[0], b.shape[1]))
    if static_correction and drop.any():
        d_disp = (c[:, drop] / omega[drop] ** 2) @ b[drop, :]
    dt = 1.0 / fs_hz
    blocks = np.array([zoh_mode(w, z, dt) for w, z in zip(omega[keep], zeta[keep])], dtype=float)
    ok, zk, bk, ck = omega[keep], zeta[keep], b[keep, :], c[:, keep]
    cont = np.ascontiguousarray
    return DiscreteModalPlant(
        fs_hz=fs_hz,
        a11=cont(blocks[:, 0]), a12=cont(blocks[:, 1]), a21=cont(blocks[:, 2]), a22=cont(blocks[:, 3]),
        g1=cont(blocks[:, 4]), g2=cont(blocks[:, 5]),
        b_in=cont(bk.T), c_disp=cont(ck), d_disp=cont(d_disp),
        c_acc_q=cont(-ck * ok ** 2), c_acc_qd=cont(-2.0 * ck * zk * ok), d_acc=cont(ck @ bk),
        omega_rad_s=cont(ok), zeta=cont(zk),
        input_names=tuple(plant.input_names), output_names=tuple(plant.output_names),
        n_dropped=int(drop.sum()), cutoff_hz=cut,
    )


def synthetic_plant(n_modes: int = 4, f_max_hz: float = 2000.0, f_min_hz: float | None = None,
                    zeta: float = 0.05, rigid: bool = True, seed: int = 0,
                    input_names=("te", "act"), output_names=("housing", "actuator")) -> ModalPlant:
    """A small seeded ModalPlant for tests and benchmarks (not a physical model).

    Mode 0 is rigid (omega = 0, zeta = 0) when ``rigid``; the others are spread log-uniformly from
    ``f_min_hz`` (default f_max/20) to ``f_max_hz`` [Hz] with damping ``zeta``. Input 0 ("te",
    metres) drives only the flexible modes with modal forces of order 1e8 N/m (a mesh stiffness);
    input 1 ("act", N) and the outputs use O(1) mode-shape entries, seeded.
    """
    rng = np.random.default_rng(seed)
    n_flex = n_modes - (1 if rigid else 0)
    if n_flex < 1:
        raise PlantInputError(f"n_modes: must be >= {2 if rigid else 1}, got {n_modes}", parameter="n_modes")
    f_lo = f_max_hz / 20.0 if f_min_hz is None else f_min_hz
    f = np.geomspace(f_lo, f_max_hz, n_flex) if n_flex > 1 else np.array([f_max_hz])
    omega = 2.0 * np.pi * f
    z = np.full(n_flex, float(zeta))
    b = np.empty((n_flex, 2))
    b[:, 0] = 1e8 * rng.uniform(0.2, 1.0, n_flex) * rng.choice([-1.0, 1.0], n_flex) * 1e-1
    b[:, 1] = rng.uniform(0.3, 1.0, n_flex) * rng.choice([-1.0, 1.0], n_flex)
    c = rng.uniform(0.3, 1.0, (2, n_flex)) * rng.choice([-1.0, 1.0], (2, n_flex))
    if rigid:
        omega = np.concatenate([[0.0], omega])
        z = np.concatenate([[0.0], z])
        b = np.vstack([[0.0, 0.5], b])
        c = np.hstack([[[0.0], [0.5]], c])
    return ModalPlant(omega_rad_s=omega, zeta=z, b_modal=b, c_disp=c,
                      input_names=tuple(input_names), output_names=tuple(output_names))


def sinusoid_input_gains(dp: DiscreteModalPlant, nu_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact sample-to-sample response of each mode to a continuous input e^{j nu t} (not held).

    Over one sample, x(n+1) = A_d x(n) + e^{j nu n T} G with
    G = int_0^T e^{A_c (T - s)} B e^{j nu s} ds = (j nu I - A_c)^{-1} (e^{j nu T} I - A_d) B, B = [0, 1]^T
    per unit modal force. Returns (G_q, G_qd), complex (n_modes,). A physical, continuous input such as
    the transmission error must use these instead of the ZOH gains g1, g2: the ZOH staircase has
    images at fs -+ f that the stiff mesh path passes to the housing acceleration and the sampling
    aliases back onto f (about -15 % on the TE -> housing path at 800 Hz, fs = 20 kHz).
    """
    T = dp.dt_s
    w = dp.omega_rad_s
    z = dp.zeta
    jn = 1j * float(nu_rad_s)
    det = w * w + jn * jn + 2.0 * z * w * jn          # det(j nu I - A_c)
    v1 = -dp.a12                                      # (e^{j nu T} I - A_d) [0, 1]^T
    v2 = np.exp(jn * T) - dp.a22
    gq = ((jn + 2.0 * z * w) * v1 + v2) / det
    gqd = (-(w * w) * v1 + jn * v2) / det
    return gq, gqd


def tone_response(dp: DiscreteModalPlant, f_hz, output: str = "acc") -> np.ndarray:
    """Sampled steady response to a continuous (not held) tone input, shape (n_f, n_out, n_in).

    The same as the continuous FRF at f for the modes kept (exactly, whatever fs): the discrete
    model with :func:`sinusoid_input_gains` has no ZOH image error. Compare with
    ``dp.frequency_response`` (ZOH input, right for a DAC-driven actuator).
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    out = np.empty((len(f), dp.n_out, dp.n_in), dtype=complex)
    for k, fk in enumerate(f):
        nu = 2.0 * np.pi * fk
        gq, gqd = sinusoid_input_gains(dp, nu)
        z = np.exp(1j * nu * dp.dt_s)
        det = (z - dp.a11) * (z - dp.a22) - dp.a12 * dp.a21
        q = ((z - dp.a22) * gq + dp.a12 * gqd) / det
        qd = (dp.a21 * gq + (z - dp.a11) * gqd) / det
        if output == "disp":
            out[k] = np.einsum("om,m,im->oi", dp.c_disp, q, dp.b_in) + dp.d_disp
        elif output == "acc":
            out[k] = (np.einsum("om,m,im->oi", dp.c_acc_q, q, dp.b_in)
                      + np.einsum("om,m,im->oi", dp.c_acc_qd, qd, dp.b_in) + dp.d_acc)
        else:
            raise PlantInputError(f"output: must be 'disp' or 'acc', got {output!r}", parameter="output")
    return out
