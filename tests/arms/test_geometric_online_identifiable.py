"""The full model's controller estimates only what the task identifies (the default,
``--online-parameters identifiable``).

On the test gantry arm (tests/data/test_odd_gantry.urdf) with a 3-joint position task, most of
the full model's 63 parameters are structurally unidentifiable; estimated online anyway
(``--online-parameters all``), the estimate wanders along those directions and seed 0 ends 8.49
times its batch fit within the run's joint range (docs/full-geometry.md). Holding them at
nominal, as the batch fit does, the online estimate is the batch fit's, in the range and held
out. What is held is analysed on a generic arm near the nominal: the directions the nominal's
special geometry hides (a tool point on the last joint's axis) are estimated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.arms.geometric_setup import perturbation
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.calibration.geometric_identifiability import analyse_geometry, held_dependent
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

ARM = Path(__file__).parents[1] / "data" / "test_odd_gantry.urdf"


def test_the_identifiable_columns_alone_end_at_the_batch_fit():
    nominal = Robot.from_urdf(ARM)
    simulation = simulate_geometry(nominal, "tool", "x,y,z", None, "full", True, True, None,
                                   0.002, 0.005, 20.0, 1000.0, 1e-4, 0, batch=True)  # fmt: skip
    experiment, run = simulation.experiment, simulation.run
    geometry, task = experiment.geometry, experiment.task
    assert len(experiment.estimated_geometry.names) == 13  # of 63: three joints move
    held = simulation.held_out
    assert held["online"] < 1.5 * held["batch"]
    active = np.array([task.active(q) for q in run.q])
    rng = np.random.default_rng(1)
    within = np.array([task.configuration(rng.uniform(active.min(0), active.max(0)))
                       for _ in range(200)])  # fmt: skip
    fit = fit_geometry(geometry, run.q, run.x, None)
    online = held_out_rms(geometry, run.theta[-1], run.theta_true, within)
    assert online < 1.2 * held_out_rms(geometry, fit.theta, run.theta_true, within)
    assert online < 5e-6  # [m]: the noise (0.1 mm) averaged over the run


def test_an_unknown_choice_is_refused():
    with pytest.raises(InvalidArgument, match="online_parameters"):
        simulate_geometry(Robot.from_urdf(ARM), "tool", "x,y,z", duration=0.1,
                          online_parameters="some")  # fmt: skip


def test_what_is_held_is_what_a_perturbed_arm_leaves_dependent():
    # the Panda's hand frame is on joint 7's axis at the nominal, so that joint's offset (and
    # what moves with it) looks dependent there; any machining error of the origins puts the
    # point off the axis, and the batch fit of a perturbed arm's noise-free data identifies it
    panda = load_robot("panda")
    joints = [f"panda_joint{i}" for i in range(1, 8)]
    geometry = GeometricModel(panda, "panda_hand", preset_names(panda, "panda_hand", "full"))
    task = Task.create(panda, "panda_hand", "x,y,z", joints, square=False)
    q = random_configurations(panda, task, 200, 0)
    at_nominal = analyse_geometry(geometry, q)
    truth = perturbation(geometry, 0.005, 0.005, 3)
    x = geometry.linearize(truth).evaluate_many(q)[0]
    identified = len(fit_geometry(geometry, q, x, None).identified)
    estimated = geometry.size - len(held_dependent(geometry, q))
    assert len(at_nominal.base_parameters) < identified == estimated
