"""The named records the fused loop takes and returns (numba typed NamedTuples: named fields, no slot indices).

Array layouts: float64, C-contiguous. J actuators, K error sensors, nd disturbance inputs, nb blocks,
H harmonics, N samples. See :mod:`avc.engine.kernel` for what each field does in the loop.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

FORM_OFF, FORM_FIR, FORM_NB = -1, 0, 1
ID_NONE, ID_OFFLINE, ID_ONLINE = 0, 1, 2
# with LoopSettings.phase_step set, the tones' cos/sin are taken from the phase every PHASOR_RESYNC samples
# and rotated by the step in between (avc.engine.kernel, before the block pass)
PHASOR_RESYNC = 256


class PlantSwitches(NamedTuple):
    """Plants that take over from the loop's plant during a run (a drifting stiffness; a mesh-frequency step,
    where only the tone gains change), S of them, each with the arrays of :class:`LoopPlantArrays` stacked on
    a leading axis; the kernel's optional last argument. At sample ``at[s]``, before its outputs, the state
    is mapped by ``transfer[s]`` and plant s steps the run from there on (until ``at[s + 1]``). Constant-speed
    tones only (no run-up grid)."""

    at: np.ndarray         # (S,) int64: the samples at which plant s takes over, increasing
    transfer: np.ndarray   # (S, 2 nb, 2 nb): [s0; s1] <- T [s0; s1] (the physical state kept), or (S, 0, 0): kept
    a: np.ndarray          # (S, 4, nb)
    bu: np.ndarray         # (S, J, 2, nb)
    bd: np.ndarray         # (S, nd, 2, nb)
    ce: np.ndarray         # (S, K, 2, nb)
    deu: np.ndarray        # (S, K, J)
    ded: np.ndarray        # (S, K, nd)
    cx: np.ndarray         # (S, J, 2, nb)
    dxu: np.ndarray        # (S, J, J)
    dxd: np.ndarray        # (S, J, nd)
    tone: np.ndarray       # (S, nt, 4, nb): the exact tones' gains (a constant speed in each stretch)


class LoopPlantArrays(NamedTuple):
    """The plant as the loop steps it: nb real 2x2 blocks, s_i(n+1) = A_i s_i(n) + increments."""

    a: np.ndarray          # (4, nb): a11, a12, a21, a22
    bu: np.ndarray         # (J, 2, nb): ZOH gains of the actuator inputs
    bd: np.ndarray         # (nd, 2, nb): ZOH gains of the held disturbance inputs (0 for tone inputs)
    ce: np.ndarray         # (K, 2, nb): error outputs
    deu: np.ndarray        # (K, J): error feedthrough of the actuators
    ded: np.ndarray        # (K, nd): error feedthrough of the disturbance samples
    cx: np.ndarray         # (J, 2, nb): actuator-coordinate displacement outputs
    dxu: np.ndarray        # (J, J)
    dxd: np.ndarray        # (J, nd)
    tone: np.ndarray       # (nt, 4, nb): Re G_0, Im G_0, Re G_1, Im G_1 of each exact tone (fixed speed)
    tone_order: np.ndarray  # (nt,): tone t is Re(G e^{j order_t phi(n)})
    tone_grid: np.ndarray  # (nt, ng, 4, nb): the same gains on a frequency grid (run-up), or ng = 0
    grid_u0: float         # grid position u(n) = grid_u0 + n grid_du of the instantaneous frequency
    grid_du: float         # (node k at u = k; cubic Lagrange on the 4 nodes around u)


class LoopSignals(NamedTuple):
    d: np.ndarray          # (N, nd): disturbance samples (feedthrough; state input where held)
    phase: np.ndarray      # (N,): reference phase phi(n) [rad] (tachometer: teeth x shaft angle)
    harm: np.ndarray       # (H,): harmonic orders of the narrowband references (FIR: of sum cos)
    xref: np.ndarray       # (N,) FIR reference samples, or (0,): sum_h cos(harm_h phi(n))
    m1: np.ndarray         # (R, N) reference noise (R = 1 FIR, 2H narrowband) or (R, 0)
    m2: np.ndarray         # (N, K) sensor noise or (0, K)
    v: np.ndarray          # (N, J) probe / auxiliary noise added to the commands, or (0, J)
    # (K, J, N) the FIR form's filtered reference r_hat_kj(n), computed before the loop (the exact model:
    # the secondary path's own recursion on x + m1), or (0, 0, 0): the FIR models Shat filter x in the loop
    rhat: np.ndarray = np.zeros((0, 0, 0))


class LoopModel(NamedTuple):
    g_re: np.ndarray       # (K, J, H, Ng): narrowband model gains Shat_kj(h w); Ng = 1 fixed, N per sample
    g_im: np.ndarray
    shat: np.ndarray       # (K, J, M): FIR models (FIR form; narrowband with shat_fir; identification)
    w0: np.ndarray         # (J, nw): initial weights, nw = L (FIR) or 2H (narrowband: cos block, sin block)


class LoopSettings(NamedTuple):
    form: int              # FORM_OFF (open loop), FORM_FIR, FORM_NB
    taps: int              # L (FIR form)
    normalized: bool
    shat_fir: bool         # narrowband: filter the references through the FIR models instead of gains
    id_mode: int           # ID_NONE, ID_OFFLINE (before n_on), ID_ONLINE (throughout)
    n_on: int              # control starts at this sample
    n_tail: int            # tail records start at this sample
    dec: int               # decimation of the e/f/x histories
    lc_block: int          # samples per learning-curve block
    w_dec: int             # decimation of the weight history (0: none)
    delay: int             # computational delay D_c >= 1 [samples]
    mu: float
    leak: np.ndarray       # (J,): 1 - mu beta_j
    eps: float
    mu_id: float           # NLMS step of the identification before n_on
    mu_online: float       # NLMS step from n_on on (online identification during control)
    f_sat: np.ndarray      # (J,): force limit [N] (inf: none)
    e_lim: float           # divergence: |e_k| above this
    u_lim: float           # divergence: |u_j| above this
    v_lim: bool            # any stack-voltage window
    kp: np.ndarray         # (J,): stack stiffness [N/m] (0: not a stack)
    s_lo: np.ndarray       # (J,): d33 V_lo [m] (-inf: none)
    s_hi: np.ndarray       # (J,): d33 V_hi [m] (+inf: none)
    # the causal guard (g_l1 with rows: on): from sample n, with P_m = max_{i<=n} |d_m(i)| and
    # D = max(max_k sum_m g_l1[k, m] P_m, 1e-30), the limits are e_lim + e_scale D and
    # max(u_lim, u_scale D + 1e-300); a non-finite d stops the run there (diverged)
    g_l1: np.ndarray = np.zeros((0, 0))   # (K, nd): l1 + |feedthrough| of each disturbance path, or (0, 0)
    e_scale: float = 0.0
    u_scale: float = 0.0
    # phi(n + 1) - phi(n) [rad] when the reference phase is a ramp (constant speed; Drive.phase_step), else 0:
    # the tones' cos/sin then rotate by order_t phase_step between resyncs (PHASOR_RESYNC)
    phase_step: float = 0.0
    # the modified FxLMS (narrowband on the FIR models Shat, shat_fir): the update's error is
    # e_mod_k = e_k - sum_j Shat_kj * (u_j + v_j) + sum_j w_j . r_hat_kj (avc.engine.kernel, step 5)
    modified: bool = False


class LoopRecords(NamedTuple):
    """What one run of the loop records (the kernel builds it; N samples, n_done of them run).

    ``error``, ``force`` and ``actuator_displacement`` hold every ``LoopSettings.dec``-th sample from 0;
    the ``tail_*`` records every sample from ``LoopSettings.n_tail`` on (rows past n_done stay 0).
    """

    block_error_energy: np.ndarray     # (N // lc_block + 1,): sum over each block of sum_k e_k^2
    error: np.ndarray                  # (N // dec + 1, K): measured error e_k (with the sensor noise)
    force: np.ndarray                  # (N // dec + 1, J): force f_j that acted (after delay and limits)
    actuator_displacement: np.ndarray  # (N // dec + 1, J): x_j at the actuator coordinates
    tail_error: np.ndarray             # (N - n_tail, K): measured error e_k
    tail_force: np.ndarray             # (N - n_tail, J)
    tail_displacement: np.ndarray      # (N - n_tail, J)
    tail_physical_error: np.ndarray    # (N - n_tail, K): y_k, the error without the sensor noise
    weights: np.ndarray                # (J, nw): the final weights
    path_models: np.ndarray            # (K, J, M): the final FIR path models Shat_kj (identified or given)
    n_done: int                        # samples run (N, or the sample at which the run stopped)
    diverged: bool                     # stopped: |e_k| or |u_j| left its limit, or a non-finite d
    n_saturated: np.ndarray            # (2,) int64: samples at which the force / voltage clamp changed a command
    weight_history: np.ndarray         # (N // w_dec + 1, J, nw) every w_dec samples, or (0, J, nw)
