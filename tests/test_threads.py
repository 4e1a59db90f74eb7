"""Results do not depend on the BLAS thread count (issue 10): the same inputs give bit-identical
outputs with 1 and 2 threads, and the library limits the pools to one thread by default."""
import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from avc.threads import blas_threads, default_threads


def _blas_threads_now():
    return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]


def test_default_is_one_thread_and_env_overrides(monkeypatch):
    monkeypatch.delenv("AVC_BLAS_THREADS", raising=False)
    assert default_threads() == 1
    with blas_threads():
        assert all(n == 1 for n in _blas_threads_now())
    monkeypatch.setenv("AVC_BLAS_THREADS", "2")
    assert default_threads() == 2
    monkeypatch.setenv("AVC_BLAS_THREADS", "zero")
    from avc.errors import InputError

    with pytest.raises(InputError, match="AVC_BLAS_THREADS"):
        default_threads()


@pytest.mark.parametrize("what", ["modes", "concepts", "fxlms", "stability"])
def test_results_identical_for_one_and_two_threads(baseline, what, monkeypatch):
    """The eigen-solution, the frequency-domain study, a closed-loop run and the stability bound give
    bit-identical numbers with the BLAS pools at 1 and at 2 threads."""
    from avc.studies.frequency import RotorFRF, concept_study
    from avc.studies.fxlms import fxlms_case

    def compute():
        if what == "modes":
            return RotorFRF.build(baseline.rotor).modes.f_hz
        if what == "concepts":
            st = concept_study(baseline, points=121)
            return np.concatenate([st.force_n(c) for c in st.force])
        if what == "stability":
            from avc.engine.arrays import loop_arrays
            from avc.engine.bounds import stability_bound
            from avc.engine.rotor import rotor_loop
            from controllers.fxlms import FxLMSConfig

            rl = rotor_loop(baseline, "c3+c4", 300.0, 0.01)
            b = stability_bound(rl.plant, loop_arrays(rl.plant, rl.displacement_outputs), FxLMSConfig(), 300.0)
            return np.array([b.mu_max, b.radius_at_default])
        js = fxlms_case(baseline, "c4", 300.0, duration_s=0.2, snr_err_db=40.0)
        return np.array(js["force_n"] + js["residual_db"] + js["residual_floor_db"] + [js["mu_max"]])

    out = []
    for n in (1, 2):   # the outer limit and the library's own (AVC_BLAS_THREADS) both at n
        monkeypatch.setenv("AVC_BLAS_THREADS", str(n))
        with threadpool_limits(limits=n):
            out.append(compute())
    assert np.array_equal(out[0], out[1])


def test_refined_rotor_modes_do_not_depend_on_the_thread_count():
    """The eigen-solution of a refined rotor (273 DOF) is bit-identical with the caller's BLAS pools at
    1 and 2 threads: plant.modal.modal_solution runs its LAPACK on one thread itself (a threaded eigh
    had moved the modes by 3e-8 Hz and broken the element-refinement test on a clean CI run)."""
    from plant.modal import modal_solution
    from plant.rotor import RotorParams, build_rotor

    m = build_rotor(RotorParams(element_refinement=4))
    out = []
    for n in (1, 2):
        with threadpool_limits(limits=n):
            out.append(modal_solution(m.M, m.K).f_hz)
    assert np.array_equal(out[0], out[1])
