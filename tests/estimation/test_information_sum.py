"""The information-sum estimator reaches batch least squares on the same noisy data."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from adaptkin.calibration.batch import subspace_fit
from adaptkin.control.controller import AdaptiveController, ControllerSettings
from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.presets import PAPER_SETTINGS, paper_experiment


def noisy_paper_run(information: str):
    settings = dataclasses.replace(
        PAPER_SETTINGS,
        information=information,
        record_interval=0.0 if information == "sum" else 0.01,
        absolute_points=True,
    )
    experiment = paper_experiment(duration=4.0, noise_std=2e-4, seed=3, settings=settings)
    return experiment, experiment.run()


def batch_least_squares(experiment, result) -> np.ndarray:
    """Least squares on every absolute position of the run, x_k - x_nom(q_k) = Y(q_k) dphi."""
    regressor = experiment.controller().regressor
    A, y = [], []
    for q, x in zip(result.q, result.x, strict=True):
        kin = regressor.evaluate(q)
        A.append(kin.Y)
        y.append(x - kin.x_nominal)
    phi0 = experiment.parameters.nominal
    return subspace_fit(np.concatenate(A), np.concatenate(y), phi0, 2, 1e-10, 1e9).phi


def test_sum_estimate_equals_batch_least_squares_where_the_stack_does_not():
    experiment, result = noisy_paper_run("sum")
    batch = batch_least_squares(experiment, result)
    batch_error = np.abs(batch - result.phi_true).max()
    assert batch_error > 1e-7  # the noise leaves an error to compare against
    assert np.abs(result.phi_hat[-1] - batch).max() < 0.1 * batch_error
    experiment, result = noisy_paper_run("stack")
    assert np.abs(result.phi_hat[-1] - result.phi_true).max() > 5 * batch_error


def test_sum_state_round_trip_continues_bit_for_bit():
    experiment, _ = noisy_paper_run("sum")
    result = dataclasses.replace(experiment, duration=0.5).run()
    controller = experiment.controller()
    args = [
        (t, q, x, xd, np.zeros(2))
        for t, q, x, xd in zip(result.t, result.q, result.x, result.x_desired, strict=True)
    ]
    for a in args[:300]:
        controller.step(*a)
    twin = AdaptiveController(
        experiment.nominal, experiment.parameters, experiment.task, experiment.settings
    )
    twin.load_state_dict(controller.state_dict())
    for a in args[300:]:
        np.testing.assert_array_equal(controller.step(*a), twin.step(*a))
    np.testing.assert_array_equal(controller.phi_hat, twin.phi_hat)
    assert controller.stack.count == twin.stack.count > 0


def test_unknown_information_mode_is_rejected():
    with pytest.raises(InvalidArgument, match="'stack' or 'sum'"):
        ControllerSettings(information="all")
