"""Benchmark: ``avc.engine.bounds.compute_stability_bound`` (method exact; ``stability_bound`` without its
per-plant memo, which would answer every call after the first from memory) for the ``avc compare`` cases on
the rotor (every concept and the two pairs it runs at once, at 150/300/500/800 Hz, 1 harmonic, the scenario's
delay, exact model): the unit-circle crossing bound (its multichannel form for the pairs, as avc runs it: no
dense eigenvalue problem; the radius at the default mu, solved only when read, is not timed) with the
closed-form phasor rule, against the former dense-eigenvalue bisection (avc.reference;
avc.engine.bounds._dense_mu_max for the pairs) with the root-based phasor bisection in the same run. The answers are checked: the new mu_max lies above the former bisection's and
within its 0.1 % (it converges from below, so an equal answer means the two did not both run), the phasor
values agree. For the pairs the time with the optional dense check (``verify=True``: one dense eigenvalue
problem at (1 - 1e-6) mu_max) is printed beside it, and its answer must be the same.

    python benchmarks/bench_stability.py [--json] [--quick]

(--quick: concepts 3 and 4 and the pair c3+c4, at 150 and 300 Hz.)

Target: <= 20 ms per call on the 75-mode rotor.
"""
from __future__ import annotations

import math
import time
from contextlib import contextmanager

import numpy as np

MESH_HZ = (150.0, 300.0, 500.0, 800.0)
TARGET_MS = 20.0


@contextmanager
def _former_bound():
    """stability_bound with the former dense bisection and root-based phasor bisection patched in."""
    import avc.engine.bounds as BD
    from avc.reference import exact_mu_max_dense, phasor_a_max_bisect

    def dense(a11, a12, a21, a22, g1, g2, b_act, hq, hqd, d_f, delay, om, sh):
        return exact_mu_max_dense(_arrays, om, sh, delay, mu_guess=1.0 / np.max(np.abs(sh)) ** 2)

    def dense_multi(arrays, om, shat, delay, mu_guess, verify=False):
        return BD._dense_mu_max(arrays, om, shat, delay, mu_guess)

    saved = BD.narrowband_mu_max, BD.phasor_a_max, BD.multichannel_mu_max
    BD.narrowband_mu_max, BD.phasor_a_max, BD.multichannel_mu_max = dense, phasor_a_max_bisect, dense_multi
    try:
        yield
    finally:
        BD.narrowband_mu_max, BD.phasor_a_max, BD.multichannel_mu_max = saved


_arrays = None   # the loop arrays of the case being timed (for the former dense bisection)


def _best_ms(fn, repeat, number):
    best = math.inf
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            out = fn()
        best = min(best, (time.perf_counter() - t) / number)
    return 1e3 * best, out


def run(quick: bool = False) -> list:
    global _arrays
    from avc.engine.arrays import loop_arrays
    from avc.engine.bounds import compute_stability_bound
    from avc.engine.rotor import rotor_loop
    from avc.scenario import load_scenario
    from avc.studies.compare import PAIRS
    from controllers.fxlms import FxLMSConfig
    from plant.rotor import CONCEPTS

    scn = load_scenario()
    dc = scn.time.delay_samples
    concepts = ("c3", "c4", PAIRS[0]) if quick else tuple(CONCEPTS) + tuple(PAIRS)
    cfg = FxLMSConfig()
    cases = []
    for c in concepts:
        rl = rotor_loop(scn, c, 300.0, 0.01)
        dp = rl.discrete
        lp = _arrays = loop_arrays(rl.plant, rl.displacement_outputs)
        for f in MESH_HZ[:2] if quick else MESH_HZ:      # (--quick: 150 and 300 Hz)
            def new():
                return compute_stability_bound(rl.plant, lp, cfg, f, dc)

            t_new, b_new = _best_ms(new, 3, 3 if quick else 5)
            t_ver = b_ver = None
            if "+" in c:
                t_ver, b_ver = _best_ms(lambda: compute_stability_bound(rl.plant, lp, cfg, f, dc, verify=True), 3,
                                        3 if quick else 5)
            with _former_bound():
                t_old, b_old = _best_ms(new, 1, 1)
            cases.append(dict(concept=c, mesh_hz=f, n_modes=dp.n_modes, new_ms=t_new, old_ms=t_old,
                              mu_max=b_new.mu_max, mu_max_old=b_old.mu_max, verify_ms=t_ver,
                              verify_same=None if b_ver is None else bool(b_ver.mu_max == b_new.mu_max),
                              rel_vs_old=b_new.mu_max / b_old.mu_max - 1.0,
                              mu_max_phasor=b_new.mu_max_phasor, mu_max_phasor_old=b_old.mu_max_phasor,
                              d_eff=int(b_new.effective_delay_samples[0])))
    new_ms = np.array([x["new_ms"] for x in cases])
    old_ms = np.array([x["old_ms"] for x in cases])
    rel = np.array([x["rel_vs_old"] for x in cases])
    rel_ph = np.array([abs(x["mu_max_phasor"] / x["mu_max_phasor_old"] - 1) for x in cases])
    # the former bisection stops <= 0.1 % below the bound; the root-based phasor bisection is good to
    # ~1e-5 at D_eff ~ 200 (np.roots near the circle)
    ok = bool(np.all((rel > 0) & (rel <= 1.001 * (1 + 1e-9) - 1)) and np.all(rel_ph < 1e-4)
              and all(x["verify_same"] is not False for x in cases))
    calls_s, calls_s_old = 1e3 / new_ms.mean(), 1e3 / old_ms.mean()
    return [dict(
        name=f"stability_bound exact, {len(cases)} compare cases ({len(concepts)} concepts and pairs x {len(cases) // len(concepts)} "
             "mesh Hz), "
             f"{cases[0]['n_modes']}-mode rotor",
        samples_per_s=calls_s, baseline="dense-eigvals bisection + np.roots phasor bisection (calls/s)",
        baseline_samples_per_s=calls_s_old, ratio=calls_s / calls_s_old, compile_s=0.0, ok=ok,
        ms_per_call_mean=float(new_ms.mean()), ms_per_call_max=float(new_ms.max()),
        baseline_ms_per_call_mean=float(old_ms.mean()), baseline_ms_per_call_max=float(old_ms.max()),
        target_ms=TARGET_MS, meets_target=bool(new_ms.max() <= TARGET_MS),
        max_rel_vs_baseline=float(np.max(np.abs(rel))), max_rel_phasor_vs_baseline=float(rel_ph.max()),
        cases=cases)]


def _describe(r) -> str:
    lines = [f"{r['name']}\n    {r['ms_per_call_mean']:.2f} ms/call mean, {r['ms_per_call_max']:.2f} max "
             f"(target {r['target_ms']:g}); baseline {r['baseline_ms_per_call_mean']:.0f} ms mean, "
             f"{r['baseline_ms_per_call_max']:.0f} max; ratio {r['ratio']:.0f}x; mu_max within "
             f"{100 * r['max_rel_vs_baseline']:.3f} % of the former bisection; ok={r['ok']}, "
             f"meets target={r['meets_target']}"]
    for c in r["cases"]:
        lines.append(f"      {c['concept']:<9} {c['mesh_hz']:5.0f} Hz  new {c['new_ms']:6.2f} ms  old {c['old_ms']:7.0f} ms  "
                     f"mu_max {c['mu_max']:.6g} (old {c['mu_max_old']:.6g})  D_eff {c['d_eff']}"
                     + ("" if c.get("verify_ms") is None else
                        f"  with verify {c['verify_ms']:.2f} ms (same mu_max: {c['verify_same']})"))
    return "\n".join(lines)


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
