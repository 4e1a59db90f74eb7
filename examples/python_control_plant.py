"""FxLMS on a python-control plant: two lightly damped modes, a 150 Hz tonal disturbance.

The plant has two inputs, [disturbance, actuator], and one error sensor (a displacement); the two
inputs drive the modes in different proportions, so the primary path P and the secondary path S
differ in shape. avc.fxlms adapts the two weights (cos, sin) of a narrowband controller, sample by
sample. At convergence the actuator cancels the disturbance at the sensor, so its amplitude is
|P| / |S|, the ratio of the two sampled (ZOH) paths at 150 Hz: the script checks that against
python-control's own discretisation. For the FIR form, pass form="fir", taps=32 (it converges
more slowly on this plant).

Run:  python examples/python_control_plant.py
"""
import control
import numpy as np

import avc

FS_HZ = 20_000.0
F_HZ = 150.0


def line_amplitude(x, f_hz, fs_hz):
    """Amplitude of the f_hz component of x by a single-bin DFT over whole periods."""
    n_per = fs_hz / f_hz
    n = int(round(int(len(x) / n_per) * n_per))
    k = np.arange(n)
    return 2.0 * abs(np.dot(x[-n:], np.exp(-2j * np.pi * f_hz * k / fs_hz))) / n


def main():
    w1, w2, zeta = 2 * np.pi * 200.0, 2 * np.pi * 420.0, 0.05     # modes at 200 and 420 Hz, 5 % damping
    a = [[0, 1, 0, 0], [-w1**2, -2 * zeta * w1, 0, 0], [0, 0, 0, 1], [0, 0, -w2**2, -2 * zeta * w2]]
    b = [[0, 0], [1.0, 0.5], [0, 0], [1.0, -2.0]]                 # columns: disturbance, actuator
    sys = control.ss(a, b, [[1, 0, 1, 0]], [[0, 0]])
    plant = avc.Plant.from_statespace(sys, fs_hz=FS_HZ, disturbance_inputs=[0],
                                      actuator_inputs=[1], error_outputs=[0])
    d = np.cos(2 * np.pi * F_HZ * np.arange(int(2 * FS_HZ)) / FS_HZ)     # 2 s of the tone
    run = avc.fxlms(plant, disturbance=d, form="narrowband", frequencies_hz=[F_HZ])

    # what cancellation needs: |u| = |P| / |S| of the ZOH-sampled paths (the delay changes only the phase)
    sysd = control.c2d(sys, 1.0 / FS_HZ, "zoh")
    g = np.asarray(sysd(np.exp(2j * np.pi * F_HZ / FS_HZ)))[0]
    u_needed = abs(g[0]) / abs(g[1])
    u_tail = line_amplitude(run.command[-int(FS_HZ // 2):, 0], F_HZ, FS_HZ)

    print(f"attenuation at {F_HZ:g} Hz: {run.attenuation_db[0]:.1f} dB")
    print(f"step size mu: {run.mu:.6g} (bound {run.mu_max:.6g})")
    print(f"command amplitude: {u_tail:.6f} (cancellation needs |P|/|S| = {u_needed:.6f})")
    assert run.attenuation_db[0] > 40.0, "the tone should be cancelled by more than 40 dB"
    assert abs(u_tail / u_needed - 1.0) < 1e-3, "the converged command should be -P/S at the line"


if __name__ == "__main__":
    main()
