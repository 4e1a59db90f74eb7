"""Benchmark of the absorber's numba RK4 kernel against scipy solve_ivp (DOP853, plain Python RHS).

    python benchmarks/bench_absorber.py [--json] [--quick]

8 s of the 3-DOF Eq. (2) model with km(t) and the transmission error (about 8e6 RK4 steps at
128 steps per period of the highest frequency), compile time reported apart (first call). The
baseline integrates the same problem on a shorter span; throughput is compared in simulated
seconds per wall second. Correctness: both solutions agree on the overlapping span, and the
rigid-mode angular momentum L stays constant in the long run (Tp = Tg Rp/Rg).
"""
from __future__ import annotations

import sys
import time

import numpy as np


def run(quick: bool = False) -> list:
    """Returns [{name, samples_per_s, baseline, baseline_samples_per_s, ratio, compile_s, ok, ...}];
    samples = RK4 steps of the kernel; the baseline's rate is in the same step units (its simulated
    seconds per wall second divided by the kernel's h)."""
    from scipy.integrate import solve_ivp

    from avc.reference import rhs_eq2_reference
    from plant import _absorber_kernels as K
    from plant import absorber as A

    p = A.AbsorberParams().with_(k0_n_per_m=6.67e7, k1_n_per_m=3.121e7, e1_m=10e-6, c_n_s_per_m=9.5)
    h, w_max = A.step_size(p)
    y0 = A.initial_state(p, "unloaded")
    pv = A.param_vector(p)
    t0 = time.perf_counter()
    K.rk4(y0, 0.0, h, 100, 10, pv, 0)           # compile (or load the cache)
    compile_s = time.perf_counter() - t0
    t_long = 1.0 if quick else 8.0
    t0 = time.perf_counter()
    res = A.simulate(p, t_long, y0=y0, h_s=h, save_every=100, chunk_steps=10 ** 9)
    wall = time.perf_counter() - t0
    steps_per_s = res.n_steps / wall
    L = A.angular_momentum(p, res.y)
    l_drift = float(np.ptp(L) / abs(L[0]))
    # baseline: same RHS in plain Python through DOP853 on a short span
    t_short = 2e-3 if quick else 5e-3
    f = rhs_eq2_reference
    t0 = time.perf_counter()
    sol = solve_ivp(lambda t, y: f(t, y, pv), (0.0, t_short), y0, method="DOP853", rtol=1e-10, atol=1e-16,
                    dense_output=True)
    wall_b = time.perf_counter() - t0
    base_sim_per_s = t_short / wall_b
    base_steps_per_s = base_sim_per_s / h
    n_cmp = int(np.searchsorted(res.t_s, t_short, side="right"))
    yb = sol.sol(res.t_s[:n_cmp]).T
    scale = np.max(np.abs(yb), axis=0)
    err = float(np.max(np.abs(res.y[:n_cmp] - yb) / scale))
    ok = bool(err < 1e-5 and l_drift < 1e-9 and np.all(np.isfinite(res.y)))
    return [{
        "name": f"absorber_eq2_rk4_{t_long:g}s",
        "samples_per_s": steps_per_s,
        "baseline": "scipy solve_ivp DOP853 rtol 1e-10, plain-Python RHS",
        "baseline_samples_per_s": base_steps_per_s,
        "ratio": steps_per_s / base_steps_per_s,
        "compile_s": compile_s,
        "ok": ok,
        "n_steps": int(res.n_steps), "h_s": h, "omega_max_rad_s": w_max, "wall_s": wall,
        "simulated_s_per_wall_s": t_long / wall, "baseline_simulated_s_per_wall_s": base_sim_per_s,
        "baseline_wall_s": wall_b, "baseline_span_s": t_short, "baseline_nfev": int(sol.nfev),
        "max_rel_diff_vs_baseline": err, "angular_momentum_rel_drift": l_drift,
        "target_wall_s": 1.5 if not quick else None,
    }]


def _describe(r) -> str:
    return (f"{r['name']}: {r['n_steps']:.3g} steps in {r['wall_s']:.2f} s "
            f"({r['samples_per_s']:.3g} steps/s, compile {r['compile_s']:.2f} s)\n"
            f"  baseline {r['baseline']}: {r['baseline_samples_per_s']:.3g} equivalent steps/s "
            f"({r['baseline_simulated_s_per_wall_s']:.3g} simulated s per wall s)\n"
            f"  ratio {r['ratio']:.0f}x; max rel diff {r['max_rel_diff_vs_baseline']:.2e}; "
            f"L drift {r['angular_momentum_rel_drift']:.2e}; ok={r['ok']}")


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv, quick_help="1 s instead of 8 s, shorter baseline")

if __name__ == "__main__":
    sys.exit(main())
