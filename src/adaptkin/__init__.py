"""adaptkin: online identification of robot-arm geometry from URDF.

The adaptive kinematic controller with integral concurrent learning of Tabrizi et al. (see
``docs/method.md``), generalised to any URDF arm through Pinocchio.
"""

from .controller import AdaptiveController, ControllerSettings
from .exceptions import AdaptkinError
from .parameters import ParameterSet
from .presets import paper_experiment
from .regressor import KinematicRegressor
from .robot import Robot
from .run_result import RunResult
from .simulation import Experiment
from .task import Task

__version__ = "0.1.0"

__all__ = [
    "AdaptiveController",
    "AdaptkinError",
    "ControllerSettings",
    "Experiment",
    "KinematicRegressor",
    "ParameterSet",
    "Robot",
    "RunResult",
    "Task",
    "paper_experiment",
]
