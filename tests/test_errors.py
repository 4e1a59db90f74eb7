"""Bad input to the public library raises avc's errors (issue 21, "Errors a Python user can catch").

Every call below is a mistake a user makes: a wrong type, a value out of range, a wrong shape, an
unknown name. Each must raise an ``avc.AvcError`` that is also the built-in a Python user expects
(ValueError for a wrong value, TypeError for a wrong type), with ``parameter`` naming the API
parameter and the message starting with that name, and it must do so before any work is done.
"""
import math

import control
import numpy as np
import pytest
import scipy.signal

import avc
from avc.cli import flag_message, main
from avc.errors import as_avc_error
from controllers.errors import ControllerInputError, ControllerStabilityError, ControllerTypeError
from plant.errors import PlantInputError, PlantTypeError

FS = 20_000.0
W0 = 2 * np.pi * 200.0
SYS = control.ss([[0, 1], [-W0 ** 2, -0.1 * W0]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
PLANT = avc.Plant.from_statespace(SYS, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
D = np.cos(2 * np.pi * 150.0 * np.arange(2000) / FS)
OK = dict(disturbance=D, form="narrowband", frequencies_hz=[150.0])
SCN = avc.load_scenario()
MODAL = ([W0], 0.05, [[1.0], [1.0]], [[1.0]], FS)
TF = control.tf([1.0], [1.0, 0.1 * W0, W0 ** 2])
LTI = scipy.signal.lti([1.0], [1.0, 0.1 * W0, W0 ** 2])

V, T = ValueError, TypeError


def ss(**kw):
    return lambda: avc.Plant.from_statespace(SYS, **{"fs_hz": FS, "disturbance_inputs": [0], **kw})


def modal(*args, **kw):
    a = list(MODAL)
    for i, v in args:
        a[i] = v
    return lambda: avc.Plant.from_modal(*a, **{"disturbance_inputs": [0], **kw})


def fx(**kw):
    return lambda: avc.fxlms(PLANT, **{**OK, **kw})


def case(**kw):
    return lambda: avc.fxlms_case(SCN, kw.pop("concept", "c4"), **{"duration_s": 0.05, **kw})


def noise(**kw):
    return lambda: avc.noise_sweep(SCN, kw.pop("concept", "c4"), **{"duration_s": 0.05, "seeds": 1, **kw})


def concepts(**kw):
    return lambda: avc.concept_study(SCN, **{"points": 11, **kw})


def combine(c="c3+c4", **kw):
    return lambda: avc.combine_study(SCN, c, **{"f_hz": [300.0, 400.0], **kw})


def sweep(tmp, **kw):
    return lambda: avc.sweep(kw.pop("spec", {}), kw.pop("out_dir", str(tmp)), **{"progress": False, **kw})


ZERO_PATH = avc.Plant.from_modal([W0], 0.05, [[1.0], [0.0]], [[1.0]], FS, disturbance_inputs=[0])

# (id, call, built-in class, parameter)
CASES = [
    # avc.Plant.from_statespace
    ("ss-sys-str", lambda: avc.Plant.from_statespace("plant", fs_hz=FS), T, "sys"),
    ("ss-sys-int", lambda: avc.Plant.from_statespace(5, fs_hz=FS), T, "sys"),
    ("ss-fs-neg", ss(fs_hz=-1.0), V, "fs_hz"),
    ("ss-fs-zero", ss(fs_hz=0), V, "fs_hz"),
    ("ss-fs-nan", ss(fs_hz=math.nan), V, "fs_hz"),
    ("ss-fs-inf", ss(fs_hz=math.inf), V, "fs_hz"),
    ("ss-fs-huge", ss(fs_hz=1e12), V, "fs_hz"),
    ("ss-fs-str", ss(fs_hz="fast"), T, "fs_hz"),
    ("ss-fs-bool", ss(fs_hz=True), T, "fs_hz"),
    ("ss-fs-none", ss(fs_hz=None), V, "fs_hz"),
    ("ss-dist-range", ss(disturbance_inputs=[5]), V, "disturbance_inputs"),
    ("ss-dist-name", ss(disturbance_inputs=["nope"]), V, "disturbance_inputs"),
    ("ss-dist-float", ss(disturbance_inputs=[1.5]), T, "disturbance_inputs"),
    ("ss-dist-bool", ss(disturbance_inputs=[True]), T, "disturbance_inputs"),
    ("ss-dist-twice", ss(disturbance_inputs=[0, 0]), V, "disturbance_inputs"),
    ("ss-act-empty", ss(actuator_inputs=[]), V, "actuator_inputs"),
    ("ss-act-overlap", ss(actuator_inputs=[0]), V, "actuator_inputs"),
    ("ss-act-range", ss(actuator_inputs=[-1]), V, "actuator_inputs"),
    ("ss-act-int", ss(actuator_inputs=7), V, "actuator_inputs"),
    ("ss-err-range", ss(error_outputs=[3]), V, "error_outputs"),
    ("ss-err-name", ss(error_outputs=["zz"]), V, "error_outputs"),
    ("ss-err-empty", ss(error_outputs=[]), V, "error_outputs"),
    ("ss-err-obj", ss(error_outputs=3.0), T, "error_outputs"),
    ("ss-inames-count", ss(input_names=("a",)), V, "input_names"),
    ("ss-inames-dup", ss(input_names=("a", "a")), V, "input_names"),
    ("ss-inames-str", ss(input_names="ab"), T, "input_names"),
    ("ss-inames-int", ss(input_names=5), T, "input_names"),
    ("ss-onames-int", ss(output_names=(3,)), V, "output_names"),
    ("tf-fs-missing", lambda: avc.Plant.from_statespace(TF), V, "fs_hz"),
    ("tf-err", lambda: avc.Plant.from_statespace(TF, fs_hz=FS, error_outputs=[2]), V, "error_outputs"),
    ("lti-fs-neg", lambda: avc.Plant.from_statespace(LTI, fs_hz=-5.0), V, "fs_hz"),
    ("dlti-fs-mismatch", lambda: avc.Plant.from_statespace(scipy.signal.dlti([1.0], [1.0, -0.5], dt=1e-3),
                                                           fs_hz=2000.0), V, "fs_hz"),
    ("dss-act-name", lambda: avc.Plant.from_statespace(control.ss(-0.5, 1.0, 1.0, 0.0, 1e-3),
                                                       actuator_inputs=["x"]), V, "actuator_inputs"),
    # avc.Plant.from_modal
    ("modal-omega-empty", modal((0, [])), V, "omega_rad_s"),
    ("modal-omega-neg", modal((0, [-1.0])), V, "omega_rad_s"),
    ("modal-omega-nan", modal((0, [math.nan])), V, "omega_rad_s"),
    ("modal-omega-str", modal((0, "fast")), T, "omega_rad_s"),
    ("modal-omega-2d", modal((0, [[W0]])), V, "omega_rad_s"),
    ("modal-zeta-shape", modal((1, [0.1, 0.2])), V, "zeta"),
    ("modal-phi-in-shape", modal((2, [[1.0, 2.0]])), V, "phi_in"),
    ("modal-phi-out-shape", modal((3, [1.0])), V, "phi_out"),
    ("modal-phi-in-complex", modal((2, [[1j], [1.0]])), V, "phi_in"),
    ("modal-fs-zero", modal((4, 0.0)), V, "fs_hz"),
    ("modal-output", modal(output="jerk"), V, "output"),
    ("modal-err-name", modal(error_outputs=["nope"]), V, "error_outputs"),
    ("discrete-dp", lambda: avc.Plant.from_discrete_modal("dp"), T, "dp"),
    # avc.Plant methods
    ("plant-index-in", lambda: PLANT.index_in("zz"), V, "name"),
    ("plant-index-out", lambda: PLANT.index_out(9), V, "name"),
    ("plant-select", lambda: PLANT.select(actuator_inputs=["zz"]), V, "actuator_inputs"),
    ("plant-impulse-taps", lambda: PLANT.impulse_response(1.5, 1, 0), T, "n_taps"),
    ("plant-impulse-zero", lambda: PLANT.impulse_response(0, 1, 0), V, "n_taps"),
    ("plant-impulse-delay", lambda: PLANT.impulse_response(8, 1, 0, delay_samples=-1), V, "delay_samples"),
    # avc.fxlms
    ("fx-plant", lambda: avc.fxlms("plant", **OK), T, "plant"),
    ("fx-form", fx(form="iir"), V, "form"),
    ("fx-form-int", fx(form=1), T, "form"),
    ("fx-narrowband-taps", fx(form="narrowband", taps=16), V, "taps"),     # refused, not ignored
    ("fx-lines-none", fx(frequencies_hz=None), V, "frequencies_hz"),
    ("fx-lines-empty", fx(frequencies_hz=[]), V, "frequencies_hz"),
    ("fx-lines-neg", fx(frequencies_hz=[-150.0]), V, "frequencies_hz"),
    ("fx-lines-nyquist", fx(frequencies_hz=[12_000.0]), V, "frequencies_hz"),
    ("fx-lines-twice", fx(frequencies_hz=[150.0, 150.0]), V, "frequencies_hz"),
    ("fx-lines-str", fx(frequencies_hz="150"), T, "frequencies_hz"),
    ("fx-lines-nan", fx(frequencies_hz=[math.nan]), V, "frequencies_hz"),
    ("fx-taps-zero", fx(form="fir", taps=0), V, "taps"),
    ("fx-taps-float", fx(form="fir", taps=1.5), T, "taps"),
    ("fx-taps-bool", fx(form="fir", taps=True), T, "taps"),
    ("fx-taps-str", fx(form="fir", taps="8"), T, "taps"),
    ("fx-mu-neg", fx(mu=-1.0), V, "mu"),
    ("fx-mu-nan", fx(mu=math.nan), V, "mu"),
    ("fx-mu-str", fx(mu="big"), T, "mu"),
    ("fx-mu-fraction-one", fx(mu_fraction=1.0), V, "mu_fraction"),
    ("fx-mu-fraction-zero", fx(mu_fraction=0), V, "mu_fraction"),
    ("fx-normalized", fx(normalized=1), T, "normalized"),
    ("fx-delay-zero", fx(delay_samples=0), V, "delay_samples"),
    ("fx-delay-float", fx(delay_samples=1.5), T, "delay_samples"),
    ("fx-delay-huge", fx(delay_samples=10 ** 6), V, "delay_samples"),
    ("fx-snr-nan", fx(snr_err_db=math.nan), V, "snr_err_db"),
    ("fx-snr-huge", fx(snr_err_db=1e308), V, "snr_err_db"),
    ("fx-snr-minus-inf", fx(snr_err_db=-math.inf), V, "snr_err_db"),
    ("fx-seed-neg", fx(seed=-1), V, "seed"),
    ("fx-seed-float", fx(seed=1.5), T, "seed"),
    ("fx-seed-huge", fx(seed=2 ** 64), V, "seed"),
    ("fx-seed-bool", fx(seed=True), T, "seed"),
    ("fx-weight-every", fx(weight_every=-1), V, "weight_every"),
    ("fx-weight-every-float", fx(weight_every=0.5), T, "weight_every"),
    ("fx-check-stability", fx(check_stability="yes"), T, "check_stability"),
    ("fx-dist-none", fx(disturbance=None), V, "disturbance"),
    ("fx-dist-str", fx(disturbance="samples"), T, "disturbance"),
    ("fx-dist-cols", fx(disturbance=np.ones((2000, 3))), V, "disturbance"),
    ("fx-dist-3d", fx(disturbance=np.ones((10, 1, 1))), V, "disturbance"),
    ("fx-dist-short", fx(disturbance=D[:5]), V, "disturbance"),
    ("fx-dist-complex", fx(disturbance=D + 0j), V, "disturbance"),
    ("fx-dist-nan", fx(disturbance=np.r_[D[:-1], math.nan]), V, "disturbance"),
    ("fx-ref-narrowband", fx(reference=D), V, "reference"),
    ("fx-ref-length", fx(form="fir", reference=D[:100]), V, "reference"),
    ("fx-leak-neg", fx(leak=-1.0), V, "leak"),
    ("fx-leak-bool", fx(leak=True), T, "leak"),
    ("fx-leak-nan", fx(leak=[math.nan]), V, "leak"),
    ("fx-model-name", fx(model="bogus"), V, "model"),
    ("fx-model-int", fx(model=5), T, "model"),
    ("fx-initial-weights", fx(initial_weights="zero"), T, "initial_weights"),
    ("fx-zero-path", lambda: avc.fxlms(ZERO_PATH, **OK), V, "actuator_inputs"),
    # avc.rotor_plant
    ("rotor-scn", lambda: avc.rotor_plant("x", "c3"), T, "scn"),
    ("rotor-concept", lambda: avc.rotor_plant(SCN, "zz"), V, "concept"),
    ("rotor-concept-int", lambda: avc.rotor_plant(SCN, 5), T, "concept"),
    ("rotor-concept-c2-pair", lambda: avc.rotor_plant(SCN, "c2+c3"), V, "concept"),
    ("rotor-concept-twice", lambda: avc.rotor_plant(SCN, "c3+c3"), V, "concept"),
    ("rotor-variant", lambda: avc.rotor_plant(SCN, "c3", "bogus"), V, "variant"),
    ("rotor-variant-int", lambda: avc.rotor_plant(SCN, "c3", 5), T, "variant"),
    ("rotor-sensors-first", lambda: avc.rotor_plant(SCN, "c3", sensors=("dvn4.uz",)), V, "sensors"),
    ("rotor-sensors-dof", lambda: avc.rotor_plant(SCN, "c3", sensors=("housing", "nope")), V, "sensors"),
    ("rotor-sensors-int", lambda: avc.rotor_plant(SCN, "c3", sensors=5), T, "sensors"),
    # avc.load_scenario
    ("scn-path-int", lambda: avc.load_scenario(5), T, "path"),
    ("scn-path-missing", lambda: avc.load_scenario("/nonexistent/scenario.toml"), V, "path"),
    ("scn-overrides-str", lambda: avc.load_scenario(None, "rotor.modal_damping=0.02"), T, "overrides"),
    ("scn-overrides-int", lambda: avc.load_scenario(None, [5]), T, "overrides"),
    ("scn-overrides-noeq", lambda: avc.load_scenario(None, ["rotor.modal_damping"]), V, "overrides"),
    ("scn-overrides-key", lambda: avc.load_scenario(None, ["rotor.bogus=1"]), V, "overrides"),
    ("scn-overrides-section", lambda: avc.load_scenario(None, ["nosuch.key=1"]), V, "overrides"),
    ("scn-key-range", lambda: avc.load_scenario(None, ["rotor.modal_damping=0"]), V, "rotor.modal_damping"),
    ("scn-key-type", lambda: avc.load_scenario(None, ["time.fs_hz=\"fast\""]), V, "time.fs_hz"),
    # avc.fxlms_case / fxlms_study
    ("case-scn", lambda: avc.fxlms_case(None, "c4"), T, "scn"),
    ("case-concept", case(concept="zz"), V, "concept"),
    ("case-mesh-neg", case(mesh_hz=-1.0), V, "mesh_hz"),
    ("case-mesh-nyquist", case(mesh_hz=1e6), V, "mesh_hz"),
    ("case-mesh-str", case(mesh_hz="300"), T, "mesh_hz"),
    ("case-harmonics-zero", case(harmonics=0), V, "harmonics"),
    ("case-harmonics-float", case(harmonics=1.5), T, "harmonics"),
    ("case-harmonics-nyquist", case(harmonics=10 ** 9), V, "harmonics"),
    ("case-duration-zero", case(duration_s=0.0), V, "duration_s"),
    ("case-duration-nan", case(duration_s=math.nan), V, "duration_s"),
    ("case-form", case(form="iir"), V, "form"),
    ("case-taps-zero", case(form="fir", taps=0), V, "taps"),
    ("case-taps-huge", case(form="fir", taps=10 ** 9), V, "taps"),
    ("case-taps-float", case(form="fir", taps=2.5), T, "taps"),
    ("case-mu-neg", case(mu=-1.0), V, "mu"),
    ("case-mu-fraction", case(mu_fraction=1.5), V, "mu_fraction"),
    ("case-normalized", case(normalized="no"), T, "normalized"),
    ("case-keep-result", case(keep_result=1), T, "keep_result"),
    ("case-leak-neg", case(leak=-0.1), V, "leak"),
    ("case-leak-count", case(leak=[0.0, 0.0, 0.0]), V, "leak"),
    ("case-model", case(model="bogus"), V, "model"),
    ("case-phase", case(model_phase_error_deg=720.0), V, "model_phase_error_deg"),
    ("case-snr-ref-nan", case(snr_ref_db=math.nan), V, "snr_ref_db"),
    ("case-snr-err-huge", case(snr_err_db=1e308), V, "snr_err_db"),
    ("case-seed-neg", case(seed=-1), V, "seed"),
    ("case-seed-huge", case(seed=18446744073709551616), V, "seed"),
    ("case-variant", case(variant="bogus"), V, "variant"),
    ("case-force-limit", case(force_limit_n=0.0), V, "force_limit_n"),
    ("case-voltage-limit", case(voltage_limit_v=-5.0), V, "voltage_limit_v"),
    ("case-voltage-limit-concept", case(concept="c1_force", voltage_limit_v=100.0), V, "voltage_limit_v"),
    ("case-sensors", case(sensors=("dvn4.uz",)), V, "sensors"),
    ("case-check-stability", case(check_stability=1), T, "check_stability"),
    ("study-taps", lambda: avc.fxlms_study(SCN, "c4", form="fir", taps=-3), V, "taps"),
    ("study-concept", lambda: avc.fxlms_study(SCN, "c9"), V, "concept"),
    # avc.noise_sweep
    ("noise-snrs-empty", noise(snrs_db=()), V, "snrs_db"),
    ("noise-snrs-str", noise(snrs_db="10"), T, "snrs_db"),
    ("noise-snrs-nan", noise(snrs_db=[math.nan]), V, "snrs_db"),
    ("noise-seeds-zero", noise(seeds=0), V, "seeds"),
    ("noise-seeds-float", noise(seeds=1.5), T, "seeds"),
    ("noise-seed-neg", noise(seed=-2), V, "seed"),
    ("noise-concept", noise(concept="zz"), V, "concept"),
    ("noise-mesh", noise(mesh_hz=0.0), V, "mesh_hz"),
    ("noise-form", noise(form="iir"), V, "form"),
    ("noise-taps", noise(taps=0), V, "taps"),
    ("noise-progress", noise(progress=5), T, "progress"),
    ("noise-scn", lambda: avc.noise_sweep("scn", "c4"), T, "scn"),
    # avc.concept_study
    ("concepts-scn", lambda: avc.concept_study(5), T, "scn"),
    ("concepts-fmin-neg", concepts(f_min_hz=-1.0), V, "f_min_hz"),
    ("concepts-fmax-huge", concepts(f_max_hz=1e9), V, "f_max_hz"),
    ("concepts-band-empty", concepts(f_min_hz=800.0, f_max_hz=300.0), V, "f_max_hz"),
    ("concepts-fmin-str", concepts(f_min_hz="low"), T, "f_min_hz"),
    ("concepts-points-one", concepts(points=1), V, "points"),
    ("concepts-points-float", concepts(points=10.5), T, "points"),
    ("concepts-points-bool", concepts(points=True), T, "points"),
    ("concepts-variant", concepts(variant="bogus"), V, "variant"),
    ("concepts-concepts", concepts(concepts=("zz",)), V, "concepts"),
    ("concepts-concepts-int", concepts(concepts=5), T, "concepts"),
    # avc.combine_study
    ("combine-scn", lambda: avc.combine_study(None, "c3+c4"), T, "scn"),
    ("combine-one", combine("c3"), V, "concepts"),
    ("combine-unknown", combine("c3+c9"), V, "concepts"),
    ("combine-c2", combine("c2+c3"), V, "concepts"),
    ("combine-int", combine(5), T, "concepts"),
    ("combine-effort", combine(effort="volts"), V, "effort"),
    ("combine-effort-int", combine(effort=3), T, "effort"),
    ("combine-power-no-stack", combine("c1_force+c1_torque", effort="power"), V, "effort"),
    ("combine-weights-str", combine(weights="heavy"), T, "weights"),
    ("combine-weights-neg", combine(weights=[1.0, -2.0]), V, "weights"),
    ("combine-f-neg", combine(f_hz=[-1.0]), V, "f_hz"),
    ("combine-f-empty", combine(f_hz=[]), V, "f_hz"),
    ("combine-variant", combine(variant="bogus"), V, "variant"),
]


@pytest.mark.parametrize("call,builtin,parameter", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_call_raises_an_avc_error_naming_the_parameter(call, builtin, parameter):
    with pytest.raises(avc.AvcError) as info:
        call()
    e = info.value
    assert isinstance(e, builtin), f"{type(e).__mro__} is not a {builtin.__name__}"
    expected = avc.InputTypeError if builtin is TypeError else avc.InputError
    assert isinstance(e, expected)
    assert e.parameter == parameter
    assert str(e).startswith(parameter + ":") or str(e).startswith(parameter + " "), str(e)


def test_the_table_is_broad():
    assert len(CASES) >= 100
    assert len({c[0] for c in CASES}) == len(CASES)


SWEEP_CASES = [
    ("spec-int", dict(spec=5), T, "spec_path_or_dict"),
    ("out-int", dict(out_dir=5), T, "out_dir"),
    ("executor", dict(executor="slurm"), V, "executor"),
    ("workers-zero", dict(workers=0), V, "workers"),
    ("workers-float", dict(workers=1.5), T, "workers"),
    ("resume", dict(resume="yes"), T, "resume"),
    ("progress", dict(progress=2), T, "progress"),
    ("dask-address", dict(executor="dask", dask_address=5), T, "dask_address"),
]


@pytest.mark.parametrize("kw,builtin,parameter", [c[1:] for c in SWEEP_CASES], ids=[c[0] for c in SWEEP_CASES])
def test_bad_sweep_call(tmp_path, kw, builtin, parameter):
    with pytest.raises(avc.AvcError) as info:
        sweep(tmp_path / "out", **kw)()
    assert isinstance(info.value, builtin) and info.value.parameter == parameter
    assert str(info.value).startswith(parameter + ":")
    assert not (tmp_path / "out").exists()          # refused before any work


def test_zero_actuator_path_is_named_in_the_users_terms():
    with pytest.raises(avc.InputError) as info:
        avc.fxlms(ZERO_PATH, **OK)
    assert str(info.value) == ("actuator_inputs: the path to error output 0 ('y[0]') is zero; nothing can be "
                               "controlled")
    assert "9223372036854775807" not in str(info.value)


def test_an_actuator_that_reaches_no_sensor_is_refused():
    # two actuators, the second (input 2) has a zero modal participation: its path is identically zero
    p = avc.Plant.from_modal([W0], 0.05, [[1.0], [1.0], [0.0]], [[1.0]], FS, disturbance_inputs=[0])
    with pytest.raises(avc.InputError, match=r"^actuator_inputs: actuator 1 \('u\[2\]'\) has a zero path"):
        avc.fxlms(p, **OK)


@pytest.mark.parametrize("count", [8, np.int64(8), np.uint8(8), np.intp(8)])
def test_a_count_takes_any_integer(count):
    run = avc.fxlms(PLANT, **{**OK, "form": "fir", "weight_every": 0}, taps=count)
    assert run.weights.shape == (1, 8)


def test_plant_and_controllers_errors_map_by_class():
    cases = [(PlantInputError("x: bad", parameter="x"), avc.InputError),
             (PlantTypeError("x: bad", parameter="x"), avc.InputTypeError),
             (ControllerInputError("x: bad", parameter="x"), avc.InputError),
             (ControllerTypeError("x: bad", parameter="x"), avc.InputTypeError),
             (ControllerStabilityError("x: bad", parameter="x"), avc.StabilityError)]
    for exc, cls in cases:
        new = as_avc_error(exc)
        assert type(new) is cls and new.parameter == "x" and str(new) == "x: bad"
    assert as_avc_error(ValueError("plain")) is None
    assert as_avc_error(avc.InputError("already")) is None


def test_avc_plant_is_a_loop_plant_and_its_errors_chain_to_plants():
    import plant.loop

    assert isinstance(PLANT, plant.loop.Plant) and isinstance(PLANT, avc.Plant)
    assert type(PLANT.select(error_outputs=[0])) is avc.Plant
    with pytest.raises(avc.InputError) as info:
        avc.Plant.from_statespace(SYS, fs_hz=-1.0)
    assert isinstance(info.value.__cause__, PlantInputError)


class _Args:
    command = "fxlms"
    taps = 32
    mesh_hz = 300.0
    voltage_limit = None
    overrides = ()
    scenario = None


@pytest.mark.parametrize("exc,line", [
    (avc.InputError("taps: expected an integer >= 1, got 0", parameter="taps"),
     "--taps: expected an integer >= 1, got 0"),
    (avc.InputError("mesh_hz must be below fs/2", parameter="mesh_hz"), "--mesh-hz: must be below fs/2"),
    (avc.InputError("voltage_limit_v: expected a finite number > 0 V", parameter="voltage_limit_v"),
     "--voltage-limit: expected a finite number > 0 V"),
    (avc.ScenarioError("overrides: 'x': expected KEY=VALUE", parameter="overrides"), "--set: 'x': expected KEY=VALUE"),
    (avc.ScenarioError("rotor.modal_damping: must be > 0", parameter="rotor.modal_damping"),
     "rotor.modal_damping: must be > 0"),                     # a scenario key has no flag: kept
    (avc.InputError("seeds: must be >= 1", parameter="seeds"), "seeds: must be >= 1"),   # not a flag of fxlms
    (avc.InputError("no parameter here"), "no parameter here"),
    (avc.InputError("out_dir: not a folder", parameter="out_dir"), "out_dir: not a folder"),   # no --out in _Args
    (avc.ScenarioError("path: file not found: x.toml", parameter="path"), "--scenario: file not found: x.toml"),
])
def test_the_cli_turns_the_parameter_into_its_flag(exc, line):
    assert flag_message(exc, _Args()) == line


def test_cli_exit_status_and_line_for_a_library_refusal(capsys):
    rc = main(["fxlms", "--concept", "c4", "--sensors", "housing,nope", "--duration-s", "0.05"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("avc fxlms: error: --sensors: unknown output DOF 'nope'")


def test_every_public_function_translates_plant_and_controllers_errors():
    import inspect

    funcs = [n for n in avc.__all__ if inspect.isfunction(getattr(avc, n))]
    assert {"fxlms", "rotor_plant", "load_scenario", "fxlms_case", "fxlms_study", "noise_sweep", "concept_study",
            "combine_study", "compare", "sweep"} <= set(funcs)
    for n in funcs:
        assert getattr(getattr(avc, n), "__wrapped__", None) is not None, n
    for n in ("from_statespace", "from_modal", "from_discrete_modal", "select", "index_in", "impulse_response"):
        assert getattr(avc.Plant, n).__wrapped__ is not None, n
