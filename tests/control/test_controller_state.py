"""The controller's state: one typed object, saved and restored field by field."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin._kernels.state import ControllerArrays, EstimatorArrays
from adaptkin.control.controller import AdaptiveController
from adaptkin.exceptions import InvalidArgument, StateFileError
from adaptkin.sim.presets import paper_experiment


def run_a_little(controller: AdaptiveController, steps: int = 200) -> None:
    experiment = paper_experiment()
    q = np.array([-0.5, 0.5])
    for k in range(steps):
        t = k * 1e-3
        xd, xd_dot = experiment.trajectory.sample(t)
        tau = controller.step(t, q, xd + 1e-3 * np.sin(t), xd, xd_dot)
        q = q + tau * 1e-3


def test_reset_after_loading_a_state_returns_to_the_loaded_initial_estimate():
    experiment = paper_experiment()
    a = AdaptiveController(
        experiment.nominal, experiment.parameters, experiment.task, experiment.settings,
        np.array([0.25, 0.3]),
    )  # fmt: skip
    run_a_little(a)
    b = experiment.controller()  # its own initial estimate: the nominal [0.2, 0.2]
    b.load_state_dict(a.state_dict())
    assert np.array_equal(b.phi_initial, [0.25, 0.3])
    b.reset()
    assert np.array_equal(b.phi_initial, [0.25, 0.3])
    assert np.array_equal(b.phi_hat, b.phi_initial)
    assert b.stack.count == 0 and b.last_t is None


def test_the_saved_state_is_every_non_scratch_field_of_the_typed_state():
    controller = paper_experiment().controller()
    run_a_little(controller, 50)
    state = controller.state_dict()
    fields = {f for f in ControllerArrays.__dataclass_fields__ if f != "estimator"}
    estimator = {f"estimator.{f}" for f in EstimatorArrays.__dataclass_fields__}
    expected = {f for f in fields | estimator if not f.split(".")[-1].startswith("scratch_")}
    meta = {"format", "settings", "param_names", "axes", "joints", "frame"}
    assert set(state) == expected | meta


def test_a_state_with_a_wrong_shape_or_a_nan_estimate_is_refused_and_changes_nothing():
    controller = paper_experiment().controller()
    run_a_little(controller, 50)
    before = controller.state_dict()
    bad_shape = dict(before, **{"estimator.S": np.zeros((3, 3))})
    with pytest.raises(InvalidArgument, match=r"estimator\.S has shape"):
        controller.load_state_dict(bad_shape)
    bad_value = dict(before, **{"estimator.phi": np.array([np.nan, 0.2])})
    with pytest.raises(InvalidArgument, match="non-finite"):
        controller.load_state_dict(bad_value)
    after = controller.state_dict()
    assert all(after[k].tobytes() == before[k].tobytes() for k in before)


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", b"not a zip at all"])
def test_loading_a_truncated_or_foreign_file_raises_the_library_error(tmp_path, content):
    experiment = paper_experiment()
    path = tmp_path / "state.npz"
    path.write_bytes(content)
    with pytest.raises(StateFileError, match="cannot load a saved state"):
        AdaptiveController.load(path, experiment.nominal, experiment.parameters, experiment.task)


def test_a_file_that_is_not_a_controller_state_is_refused(tmp_path):
    experiment = paper_experiment()
    path = tmp_path / "other.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(StateFileError, match="not a saved controller state"):
        AdaptiveController.load(path, experiment.nominal, experiment.parameters, experiment.task)
