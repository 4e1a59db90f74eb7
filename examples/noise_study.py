"""Sensor and reference noise against the controlled mesh line, with its figure.

avc.noise_sweep runs the narrowband FxLMS loop on the rotor (concept 4, 300 Hz mesh) with noise on
the error sensor or on the reference at each SNR, several seeds each, and puts the simulated
mesh-line residual beside the paper's Eq. 21 and the converged loop's own prediction.
Sensor noise does not bias the weights: the residual at the line is the noise itself, so 40 dB
more sensor SNR gives 40 dB less residual. avc.report.fxlms.write_noise_report writes noise.json
and noise.png into the folder given (atomically: both or neither).

Run:  python examples/noise_study.py OUT_DIR
"""
import sys

import avc
from avc.report.fxlms import write_noise_report


def main(out_dir):
    scn = avc.load_scenario()
    js = avc.noise_sweep(scn, "c4", mesh_hz=300.0, snrs_db=(0, 20, 40), duration_s=1.0, seeds=3)
    files = write_noise_report(out_dir, js)
    sensor = {r["snr_db"]: r for r in js["rows"] if r["noise"] == "sensor"}
    print(f"uncontrolled line: {sensor[0]['uncontrolled_db']:.2f} dB re 1 m/s^2")
    for snr, r in sorted(sensor.items()):
        print(f"sensor SNR {snr:4.0f} dB: residual {r['residual_db']:.2f} dB, Eq. 21 {r['eq21_db']:.2f} dB, "
              f"loop {r['loop_db']:.2f} dB")
    print("wrote " + ", ".join(files) + f" to {out_dir}")
    drop = sensor[0]["residual_db"] - sensor[40]["residual_db"]
    assert abs(drop - 40.0) < 0.5, f"40 dB more sensor SNR should give 40 dB less residual, got {drop:.2f}"
    for r in sensor.values():
        assert abs(r["residual_db"] - r["loop_db"]) < 6.0       # 3 seeds: a few dB of sampling spread
    assert "noise.png" in files


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python examples/noise_study.py OUT_DIR")
    main(sys.argv[1])
