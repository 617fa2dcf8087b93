"""adaptkin: online identification of robot-arm geometry from URDF.

The adaptive kinematic controller with integral concurrent learning of Tabrizi et al. (see
``docs/method.md``), generalised to any URDF arm through Pinocchio.
"""

from adaptkin.control.controller import AdaptiveController, ControllerSettings
from adaptkin.control.geometric_controller import GeometricController
from adaptkin.estimation.estimator import Estimator, EstimatorSettings
from adaptkin.exceptions import AdaptkinError
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.presets import paper_experiment
from adaptkin.sim.run_result import RunResult

__version__ = "0.1.0"

__all__ = [
    "AdaptiveController",
    "AdaptkinError",
    "ControllerSettings",
    "Estimator",
    "EstimatorSettings",
    "Experiment",
    "GeometricController",
    "GeometricModel",
    "KinematicRegressor",
    "ParameterSet",
    "Robot",
    "RunResult",
    "Task",
    "paper_experiment",
]
