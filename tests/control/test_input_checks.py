"""Inputs the controller and its saved state refuse with the library's own errors: rotations
that are not rotations, positions given as strings, NaN in a state, truncated or foreign files."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.setup import load_robot
from adaptkin.control.controller import AdaptiveController
from adaptkin.estimation.estimator import Estimator, EstimatorSettings
from adaptkin.exceptions import InvalidArgument, StateFileError
from adaptkin.io.logs import read_log
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.task import Task
from adaptkin.sim.presets import paper_experiment

POSE = "x,y,z,rx,ry,rz"


@pytest.fixture(scope="module")
def pose_controller():
    robot = load_robot("ur3")
    parameters = ParameterSet(robot, ["elbow_joint.z"])
    task = Task.create(robot, "tool0", POSE, robot.one_dof_joint_names)
    q = np.array([0.1, -1.0, 1.2, -1.5, -1.4, 0.3])
    pose = robot.frame_pose(task.configuration(q), "tool0")
    return robot, parameters, task, q, pose


@pytest.mark.parametrize(
    "bad",
    [
        lambda R: 1.01 * R,  # scaled
        lambda R: R + 1e-3 * np.ones((3, 3)),  # sheared
        lambda R: -R,  # a reflection: orthonormal, det -1
    ],
)
def test_a_rotation_that_is_not_one_is_refused_and_nothing_changes(pose_controller, bad):
    robot, parameters, task, q, pose = pose_controller
    controller = AdaptiveController(robot, parameters, task)
    x = np.concatenate([pose.translation, np.zeros(3)])
    R = pose.rotation
    controller.step(0.0, q, x, x, np.zeros(6), R, R)
    before = controller.state_dict()
    with pytest.raises(InvalidArgument, match="rotation"):
        controller.step(0.001, q, x, x, np.zeros(6), bad(R), R)
    with pytest.raises(InvalidArgument, match="rotation_desired"):
        controller.step(0.001, q, x, x, np.zeros(6), R, bad(R))
    after = controller.state_dict()
    assert all(after[k].tobytes() == before[k].tobytes() for k in before)
    # a rotation rounded to float32 (a sensor's) is still accepted
    R32 = pin.exp3(np.array([0.3, -0.2, 1.0])).astype(np.float32).astype(float)
    controller.step(0.002, q, x, x, np.zeros(6), R32, R)


def test_positions_given_as_strings_are_a_library_error():
    controller = paper_experiment().controller()
    with pytest.raises(InvalidArgument, match="'q'|q:"):
        controller.step(0.0, ["a", "b"], [0.1, 0.2], [0.1, 0.2], [0.0, 0.0])
    with pytest.raises(InvalidArgument, match="x_desired"):
        controller.step(0.0, [0.1, 0.2], [0.1, 0.2], ["1", "b"], [0.0, 0.0])
    with pytest.raises(InvalidArgument, match="q_active|q"):
        controller.task.configuration(["a", "b"])


@pytest.mark.parametrize("key", ["estimator.S", "estimator.b", "estimator.gate_residuals",
                                 "estimator.ring", "control_gain", "estimator.upper"])  # fmt: skip
def test_a_state_holding_nan_anywhere_is_refused(key):
    experiment = paper_experiment()
    controller = experiment.controller()
    q = np.array([-0.5, 0.5])
    for k in range(30):
        xd, xd_dot = experiment.trajectory.sample(k * 1e-3)
        q = q + 1e-3 * controller.step(k * 1e-3, q, xd, xd, xd_dot)
    state = controller.state_dict()
    bad = dict(state)
    bad[key] = state[key].copy()
    bad[key].flat[0] = np.nan
    with pytest.raises(InvalidArgument, match=rf"{key.replace('.', '[.]')} holds NaN"):
        controller.load_state_dict(bad)
    after = controller.state_dict()
    assert all(after[k].tobytes() == state[k].tobytes() for k in state)
    if key in ("estimator.S", "estimator.b"):  # the estimator alone refuses it too
        estimator = Estimator(EstimatorSettings(), np.zeros(2), 2)
        own = estimator.state_dict()
        name = key.split(".", 1)[1]
        own[name] = np.full_like(own[name], np.nan)
        with pytest.raises(InvalidArgument, match=f"{name} holds NaN"):
            estimator.load_state_dict(own)


def test_a_state_with_unbounded_projection_and_no_window_yet_still_loads():
    estimator = Estimator(EstimatorSettings(bounds=(-np.inf, np.inf)), np.zeros(2), 2)
    state = estimator.state_dict()
    assert np.isinf(state["lower"]).all() and np.isinf(state["window_last_t"]).all()
    assert np.isnan(state["stack_t"]).all()
    estimator.load_state_dict(state)


def test_truncated_or_foreign_files_raise_the_library_error(tmp_path):
    experiment = paper_experiment()
    saved = experiment.controller().save(tmp_path / "state.npz").read_bytes()
    names = experiment.nominal, experiment.parameters, experiment.task
    for cut in (10, len(saved) // 3, len(saved) // 2, len(saved) - 5):
        path = tmp_path / f"cut{cut}.npz"
        path.write_bytes(saved[:cut])
        with pytest.raises(StateFileError):
            AdaptiveController.load(path, *names)
    for settings in ("not json", '{"window": "a"}', "[1, 2]"):
        path = tmp_path / "foreign.npz"
        np.savez(path, format=np.array("adaptkin.controller/2"), settings=np.array(settings))
        with pytest.raises(StateFileError, match="settings"):
            AdaptiveController.load(path, *names)
    # a truncated run.npz read as a log
    run = tmp_path / "run.npz"
    run.write_bytes(saved[: len(saved) // 2])
    with pytest.raises(Exception) as info:
        read_log(run)
    assert type(info.value).__name__ == "LogFormatError"
