"""Test helpers: a discrete modal plant (plant.discrete.DiscreteModalPlant with inputs ("te", actuator)
and outputs ("housing", "actuator")) run through the one engine, as the rotor studies do."""
from avc.engine.drive import mesh_drive
from avc.engine.loop import run_closed_loop
from avc.engine.paths import primary_path, secondary_path
from plant.loop import Plant


def loop_plant(dp):
    """The Plant of ``dp``: disturbance "te", actuator = the other input, error = housing acceleration,
    plus the actuator displacement output "actuator_disp"."""
    return Plant.from_discrete_modal(dp, outputs=[("housing", "acc"), ("actuator", "disp")],
                                     error_outputs=["housing_acc"])


def run(dp, exc, config, **kw):
    return run_closed_loop(loop_plant(dp), mesh_drive(exc), config, displacement_outputs=["actuator_disp"], **kw)


def sec(dp, f_hz, delay=1):
    """S(e^{jwT}) of the single path, (n_f,)."""
    return secondary_path(loop_plant(dp), f_hz, delay)[:, 0, 0]


def prim(dp, f_hz):
    """TE -> housing acceleration tone response, (n_f,)."""
    return primary_path(loop_plant(dp), f_hz)[:, 0, 0]


def arrays(dp):
    """The loop arrays of ``dp`` (no tones)."""
    from avc.engine.arrays import loop_arrays

    return loop_arrays(loop_plant(dp), ["actuator_disp"])


def bound(dp, config, f_hz, delay=1, **kw):
    from avc.engine.bounds import stability_bound

    pl = loop_plant(dp)
    from avc.engine.arrays import loop_arrays

    return stability_bound(pl, loop_arrays(pl, ["actuator_disp"]), config, f_hz, delay, **kw)


def gain_arrays(d_f=1.0):
    """Loop arrays of a plant with no blocks and a direct gain d_f from the actuator to the error (with
    the loop's delay D: S = d_f z^{-D})."""
    import numpy as np

    from avc.engine.kernel import LoopPlantArrays

    z = np.zeros
    return LoopPlantArrays(a=z((4, 0)), bu=z((1, 2, 0)), bd=z((1, 2, 0)), ce=z((1, 2, 0)), deu=np.array([[d_f]]),
                           ded=z((1, 1)), cx=z((1, 2, 0)), dxu=z((1, 1)), dxd=z((1, 1)), tone=z((0, 4, 0)),
                           tone_order=z(0), tone_grid=z((0, 0, 4, 0)), grid_u0=0.0, grid_du=0.0)
