"""The full-model controller's saved state: a run stopped, saved, loaded into a fresh
controller and continued is the uninterrupted run, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.control.controller import AdaptiveController
from adaptkin.control.geometric_controller import GeometricController
from adaptkin.control.relinearization import RelinearizationSettings
from adaptkin.exceptions import InvalidArgument, StateFileError
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.task import Task


@pytest.fixture(scope="module")
def experiment():
    ur5 = load_robot("ur5")
    # a small reservoir and a short interval: thinning, re-linearisations and rebuilds in
    # progress all happen within the run, so the saves below catch them
    # (rebuild_steps=8: from 17 points on, a step re-linearises more than chunk points)
    relinearization = RelinearizationSettings(
        reservoir=64, min_interval=0.05, chunk=2, rebuild_steps=8
    )
    return geometric_arm_experiment(
        ur5, axes="x,y,z,rx,ry,rz", model="offsets", duration=1.2, rate=250.0, seed=3,
        noise_std=1e-5, relinearization=relinearization,
    )  # fmt: skip


class Resumed:
    """Drives a run, saving the controller every ``every`` steps and continuing on a fresh
    controller loaded from the file."""

    def __init__(self, experiment, folder, every):
        self.experiment, self.folder, self.every = experiment, folder, every
        self.ctl = experiment.controller()
        self.steps, self.pending = 0, 0

    def step(self, *args):
        if self.steps and self.steps % self.every == 0:
            path = self.ctl.save(self.folder / f"state_{self.steps}.npz")
            self.pending += int(self.ctl.state_dict()["counters"][3])
            e = self.experiment
            self.ctl = GeometricController.load(path, e.estimated_geometry, e.task)
        self.steps += 1
        return self.ctl.step(*args)

    def __getattr__(self, name):
        return getattr(self.ctl, name)


def test_a_resumed_run_is_the_uninterrupted_run_bit_for_bit(experiment, tmp_path) -> None:
    straight = experiment.run()
    driver = Resumed(experiment, tmp_path, every=23)
    resumed = experiment.run(driver)  # type: ignore[arg-type]
    assert straight.relinearizations > 2 and driver.pending > 0  # the saves saw rebuilds
    for name in ("theta", "tau", "e", "q"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(straight, name))
    assert resumed.relinearizations == straight.relinearizations


def test_state_round_trip_keeps_every_entry(experiment, tmp_path) -> None:
    ctl = experiment.controller()
    experiment_short = type(experiment)(**{**experiment.__dict__, "duration": 0.5})
    experiment_short.run(ctl)
    state = ctl.state_dict()
    loaded = GeometricController.load(ctl.save(tmp_path / "s.npz"), ctl.geometry, ctl.task)
    again = loaded.state_dict()
    assert set(again) == set(state)
    for key in state:  # bytes: NaN (an unknown sigma_min) equals itself
        assert again[key].dtype == state[key].dtype and again[key].shape == state[key].shape
        assert again[key].tobytes() == state[key].tobytes(), key


def test_a_state_written_before_compliances_loads_and_resumes_the_same(
    experiment, tmp_path
) -> None:
    """Files of versions before the compliances lack ``arrays.scale_*``; without compliances
    in the model those are empty, so the file is complete and resumes as written."""
    ctl = experiment.controller()
    type(experiment)(**{**experiment.__dict__, "duration": 0.5}).run(ctl)
    state = ctl.state_dict()
    old = {k: v for k, v in state.items() if not k.startswith("arrays.scale_")}
    assert len(old) == len(state) - 2
    path = tmp_path / "old.npz"
    np.savez(path, **old)
    loaded = GeometricController.load(path, ctl.geometry, ctl.task)
    again = loaded.state_dict()
    assert set(again) == set(state)
    for key in state:
        assert again[key].tobytes() == state[key].tobytes(), key


def test_missing_scale_fields_are_not_invented_for_a_compliant_model() -> None:
    from adaptkin.control.geometric_state import with_scale_fields

    class Arrays:  # the installed fields of a model with two compliances
        scale_columns, scale_values = np.array([3, 7]), np.zeros(2)

    state = {"arrays.lin_theta": np.zeros(2)}
    assert with_scale_fields(state, Arrays()) is state  # type: ignore[arg-type]
    Arrays.scale_columns, Arrays.scale_values = np.zeros(0, int), np.zeros(0)
    filled = with_scale_fields(state, Arrays())  # type: ignore[arg-type]
    assert filled["arrays.scale_columns"].shape == (0,) and "arrays.scale_values" in filled


def test_truncated_or_foreign_files_raise_state_file_error(experiment, tmp_path) -> None:
    ctl = experiment.controller()
    path = ctl.save(tmp_path / "state.npz")
    data = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(StateFileError):
        GeometricController.load(tmp_path / "cut.npz", ctl.geometry, ctl.task)
    robot = ctl.geometry.robot
    task = Task.create(robot, ctl.task.frame, "x,y,z", list(ctl.task.joints[:3]))
    translation = AdaptiveController(robot, ParameterSet(robot, ["shoulder_lift_joint.*"]), task)
    foreign = translation.save(tmp_path / "translation.npz")
    with pytest.raises(StateFileError, match="not a saved controller state"):
        GeometricController.load(foreign, ctl.geometry, ctl.task)


def test_a_state_of_another_model_is_refused_and_changes_nothing(experiment, tmp_path) -> None:
    ctl = experiment.controller()
    other = GeometricModel(ctl.geometry.robot, ctl.geometry.frame, ctl.geometry.names[:-1])
    other_ctl = GeometricController(
        other, ctl.task, experiment.settings, experiment.relinearization
    )
    before = ctl.state_dict()
    with pytest.raises(InvalidArgument, match="param_names differs"):
        ctl.load_state_dict(other_ctl.state_dict())
    state = dict(before)
    state["reservoir.counters"] = np.array([5, 1, 5])  # claims points it does not hold
    with pytest.raises(InvalidArgument, match="reservoir"):
        ctl.load_state_dict(state)
    state = dict(before)
    state["held_theta"] = np.full_like(before["held_theta"], np.nan)
    with pytest.raises(InvalidArgument, match="held_theta holds non-finite"):
        ctl.load_state_dict(state)
    after = ctl.state_dict()
    for key in before:
        assert after[key].tobytes() == before[key].tobytes(), key
