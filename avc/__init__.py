"""avc: active vibration control of gear transmissions, as a library with a command line on top.

The engine runs filtered-X LMS (narrowband or FIR, one or several actuators and sensors) on any linear
plant: a python-control or scipy system, modal data, or the geared rotor of Guan et al. (2004).

>>> import avc
>>> plant = avc.rotor_plant(avc.load_scenario(), "c4")      # the FE rotor, concept 4
>>> plant.input_names
('te', 'c4')
"""

from importlib.metadata import PackageNotFoundError as _NotInstalled, version as _version

try:                                  # the installed distribution's version, one source: pyproject.toml
    __version__ = _version("avc")
except _NotInstalled:                 # run from a source tree that was never installed
    __version__ = "0+unknown"

from avc.api import FxLMSRun, fxlms  # noqa: E402
from avc.engine.rotor import rotor_plant  # noqa: E402
from avc.errors import (AvcError, InputError, InputTypeError, ScenarioError, StabilityError,  # noqa: E402
                        WorkLimitError, translate_errors)
from avc.loop_plant import Plant  # noqa: E402
from avc.scenario import load_scenario  # noqa: E402
from avc.studies.combine import combine_study  # noqa: E402
from avc.studies.compare import run_compare as compare  # noqa: E402
from avc.studies.controllers import controller_benchmark  # noqa: E402
from avc.studies.frequency import concept_study  # noqa: E402
from avc.studies.fxlms import fxlms_case, fxlms_study, noise_sweep  # noqa: E402
from avc.studies.goals import goal_compare, goal_optimum, goal_plant  # noqa: E402
from avc.studies.paths import path_study  # noqa: E402
from avc.sweep import run_sweep as sweep  # noqa: E402

# The boundary: whatever plant or controllers refuse inside these leaves as an AvcError (avc.Plant
# does the same for its constructors and methods, avc/loop_plant.py).
(fxlms, rotor_plant, load_scenario, combine_study, compare, concept_study, fxlms_case, fxlms_study, noise_sweep,
 goal_optimum, goal_plant, goal_compare, path_study, sweep, controller_benchmark) = map(
    translate_errors, (fxlms, rotor_plant, load_scenario, combine_study, compare, concept_study, fxlms_case,
                       fxlms_study, noise_sweep, goal_optimum, goal_plant, goal_compare, path_study, sweep,
                       controller_benchmark))
del translate_errors

__all__ = ["Plant", "fxlms", "FxLMSRun", "rotor_plant", "load_scenario", "fxlms_case", "fxlms_study",
           "noise_sweep", "goal_optimum", "goal_plant", "goal_compare", "path_study", "concept_study",
           "combine_study", "compare", "sweep", "controller_benchmark", "AvcError", "InputError",
           "InputTypeError", "ScenarioError", "StabilityError", "WorkLimitError", "__version__"]
