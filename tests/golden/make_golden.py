"""Regenerate the golden JSON of the closed-loop engine (issue 9: the rotor through the new engine
gives the numbers of the old one).

    python tests/golden/make_golden.py

Taken with the closed-loop kernel that came before avc/engine (removed in fb327fb) after the physics
corrections of issue 8 (run from a checkout of the commit before the engine change, whose
line_noise_power had been given the eigen closed form of avc/engine/noise.py: its Lyapunov solve was 1.3 dB off on the stiff c1_torque loop);
tests/test_golden.py checks the current code against them. Running this script on a later tree
regenerates them from the current engine instead.
Each case is an ``avc`` command line; its JSON output is stored under the case's name.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

CASES = {
    "fxlms_c4_300_nb": ["fxlms", "--concept", "c4", "--mesh-hz", "300", "--duration-s", "1", "--json"],
    "fxlms_c1force_800_fir": ["fxlms", "--concept", "c1_force", "--mesh-hz", "800", "--form", "fir",
                              "--duration-s", "1", "--json"],
    "fxlms_c3_500_identified": ["fxlms", "--concept", "c3", "--mesh-hz", "500", "--model", "identified",
                                "--duration-s", "1", "--json"],
    "fxlms_c4_runup_250_350": ["fxlms", "--concept", "c4", "--mesh-hz", "250", "--mesh-hz-end", "350",
                               "--duration-s", "1", "--json"],
    "fxlms_c1torque_150_h2_refnoise": ["fxlms", "--concept", "c1_torque", "--mesh-hz", "150", "--duration-s", "1",
                                       "--snr-ref-db", "30", "--seed", "4", "--json",
                                       "--set", "time.te_harmonics_m=[10e-6, 3e-6]", "--set", "time.te_phases_deg=[0, 30]",
                                       "--harmonics", "2"],
    "compare": ["compare", "--duration-s", "1", "--json"],
}


def run(args, out_dir):
    env = dict(os.environ, MPLBACKEND="Agg")
    extra = ["--out", str(out_dir)] if args[0] == "compare" else []
    r = subprocess.run([sys.executable, "-m", "avc", *args, *extra], capture_output=True, text=True, env=env,
                       check=True)
    return json.loads(r.stdout)


if __name__ == "__main__":
    import tempfile

    here = Path(__file__).parent
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in CASES.items():
            js = run(args, Path(tmp) / name)
            (here / f"{name}.json").write_text(json.dumps({"command": ["avc", *args], "result": js}, indent=1))
            print("wrote", name)
