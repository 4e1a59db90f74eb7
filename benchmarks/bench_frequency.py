"""Benchmark: the 901-point sweep of all five concepts (vectorised modal sums), against
python-control's frequency_response and a direct damped solve per frequency, in the same run.

    python benchmarks/bench_frequency.py [--json] [--quick]
"""
from __future__ import annotations

import time

import numpy as np


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def run(quick: bool = False) -> list:
    import control

    from avc.studies.frequency import RotorFRF, concept_study
    from avc.scenario import load_scenario
    from plant.modal import damping_matrix, state_space
    from plant.rotor import CONCEPTS, concept_vector, modal_plant

    scn = load_scenario()
    n = 901
    repeat = 3 if quick else 10
    t_setup, _ = _best(lambda: (RotorFRF.build(scn.rotor), RotorFRF.build(scn.rotor, concept2=True)), 3)
    t_sweep, study = _best(lambda: concept_study(scn, 100, 1000, n), repeat)

    # baseline 1: python-control frequency_response of each concept's state-space model
    f = study.f_hz
    w = 2 * np.pi * f
    systems = {c: state_space(modal_plant(scn.rotor, c)) for c in CONCEPTS}

    # (--quick: on every 10th point, its rate scaled to the 901; each point costs the same solve)
    sub_c = np.arange(0, n, 10) if quick else np.arange(n)

    def ctrl_sweep():
        out = {}
        for c, s in systems.items():
            H = np.asarray(control.frequency_response(s, w[sub_c]).complex)
            out[c] = -H[0, 0] * study.te_m / H[0, 1]
        return out

    t_ctrl, F_ctrl = _best(ctrl_sweep, 1 if quick else 3)
    t_ctrl *= n / len(sub_c)
    err_ctrl = max(np.max(np.abs(F_ctrl[c] - study.force[c][sub_c]) / np.abs(study.force[c][sub_c])) for c in CONCEPTS)

    # baseline 2: direct damped solve at every frequency (one concept plant, 75 DOF), on a subset
    pl = RotorFRF.build(scn.rotor)
    C = damping_matrix(pl.model.M, pl.modes)
    fv = concept_vector(pl.model, "c3")
    sub = np.arange(0, n, 10 if quick else 3)

    def direct():
        out = []
        h = pl.model.dof["housing"]
        for k in sub:
            Z = pl.model.K - w[k] ** 2 * pl.model.M + 1j * w[k] * C
            X = np.linalg.solve(Z, np.column_stack([pl.model.te_force, fv]))
            out.append(-X[h, 0] * study.te_m / X[h, 1])
        return np.array(out)

    t_direct, F_direct = _best(direct, 1)
    err_direct = np.max(np.abs(F_direct - study.force["c3"][sub]) / np.abs(study.force["c3"][sub]))
    t_direct_full = t_direct * n / len(sub)
    ok = bool(err_ctrl < 1e-9 and err_direct < 1e-6 and 400 < (study.crosspoint_hz or 0) < 700)
    pts = n * len(CONCEPTS)
    return [
        {"name": "frequency sweep, 901 points x 5 concepts (modal sum)", "samples_per_s": pts / t_sweep,
         "cases_per_s": 1.0 / t_sweep, "wall_s": t_sweep, "setup_s": t_setup,
         "baseline": "control.frequency_response", "baseline_samples_per_s": pts / t_ctrl,
         "ratio": t_ctrl / t_sweep, "compile_s": 0.0, "ok": ok, "max_rel_err_vs_baseline": err_ctrl,
         "points": n, "concepts": len(CONCEPTS), "crosspoint_hz": study.crosspoint_hz},
        {"name": "frequency sweep vs direct damped solve (75x75 per point)", "samples_per_s": pts / t_sweep,
         "cases_per_s": 1.0 / t_sweep, "wall_s": t_sweep,
         "baseline": "numpy.linalg.solve per frequency", "baseline_samples_per_s": n / t_direct_full,
         "ratio": (t_direct_full * len(CONCEPTS)) / t_sweep, "compile_s": 0.0, "ok": ok,
         "max_rel_err_vs_baseline": float(err_direct)},
    ]


def _describe(r) -> str:
    return (f"{r['name']}: {r['wall_s'] * 1e3:.1f} ms per sweep ({r['samples_per_s']:.3g} points/s), "
            f"{r['baseline']}: {r['baseline_samples_per_s']:.3g} points/s, ratio {r['ratio']:.1f}x, ok={r['ok']}")


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)

if __name__ == "__main__":
    raise SystemExit(main())
