"""The rotor's four actuator concepts compared, in the frequency domain and in closed loop.

For each concept the script takes the force that cancels the housing vibration at a 300 Hz mesh
frequency from the frequency-domain study (Guan's Eq. 13, avc.concept_study) and runs the
narrowband FxLMS loop on the FE rotor at the same mesh frequency (avc.fxlms_case, 40 dB sensor SNR).
The loop's converged force is the required force: the controller finds, by adaptation, what the
frequency-domain model says it needs. Torque concepts (1 torque, 2) are reported as T / R_g.

Run:  python examples/rotor_concepts.py [MESH_HZ]
"""
import sys

import numpy as np

import avc

CONCEPTS = ("c1_torque", "c1_force", "c2", "c3", "c4")


def main(mesh_hz=300.0):
    scn = avc.load_scenario()                      # the built-in baseline scenario
    study = avc.concept_study(scn)                 # 100-1000 Hz, all concepts
    i = int(np.argmin(np.abs(study.f_hz - mesh_hz)))
    assert abs(study.f_hz[i] - mesh_hz) < 1e-9, "pick a mesh frequency on the study's 1 Hz grid"
    print(f"3/4 cross-point: {study.crosspoint_hz:.1f} Hz")
    print(f"{'concept':10s} {'required [N]':>12s} {'FxLMS [N]':>10s} {'attenuation [dB]':>17s}")
    for c in CONCEPTS:
        required = float(study.force_n(c)[i])
        run = avc.fxlms_case(scn, c, mesh_hz=mesh_hz, duration_s=1.0, snr_err_db=40.0)
        print(f"{c:10s} {required:12.4f} {run['force_n'][0]:10.4f} {run['attenuation_db'][0]:17.1f}")
        assert not run["diverged"]
        assert abs(run["force_n"][0] / required - 1.0) < 0.02, "converged force = Eq. 13's force"
        assert run["attenuation_db"][0] > 30.0
    if mesh_hz < study.crosspoint_hz:     # below the cross-point the bearing (c3) needs more than c4
        assert study.force_n("c3")[i] > study.force_n("c4")[i]


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:2]))
