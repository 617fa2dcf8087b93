"""Control law, update law and their discretisation."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.control.controller import AdaptiveController, ControllerSettings
from adaptkin.control.law import damped_solve
from adaptkin.estimation.laws import update_law_step
from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.experiment import Experiment
from adaptkin.sim.presets import PAPER_SETTINGS, paper_experiment


def lyapunov(result, gamma: float) -> np.ndarray:
    """V of eq. (16) along a run."""
    phi_tilde = result.phi_true - result.phi_hat
    return 0.5 * (result.e**2).sum(axis=1) + 0.5 * (phi_tilde**2).sum(axis=1) / gamma


def test_lyapunov_function_never_increases_once_the_stack_is_non_empty():
    result = paper_experiment(duration=4.0).run()
    V = lyapunov(result, gamma=0.5)
    start = int(np.argmax(result.lambda_min > 0))
    assert 0 < start < 50
    assert np.all(np.diff(V[start:]) <= 0.0)
    assert V[-1] < 1e-4 * V[start]


def test_the_printed_sign_of_the_learning_term_makes_the_estimate_diverge():
    """Eq. (11) as printed: phihat_dot = ... - kcl Gamma sum W_i^T (X_i - W_i phihat)."""
    rng = np.random.default_rng(0)
    W = [rng.normal(0, 0.2, (2, 2)) for _ in range(5)]
    phi = np.array([0.6, 0.4])
    S = sum(w.T @ w for w in W)
    b = sum(w.T @ (w @ phi) for w in W)
    gamma, zero_W, zero_e = np.full(2, 0.5), np.zeros((2, 2)), np.zeros(2)
    good = bad = np.array([0.2, 0.2])
    for _ in range(200):
        good = update_law_step(good, 1e-3, gamma, zero_W, zero_e, 1e4, S, b)
        # the printed sign is the corrected law with the learning gain negated (explicit step)
        bad = bad + 1e-3 * (-1e4) * gamma * (b - S @ bad)
    assert np.abs(good - phi).max() < 1e-6
    assert np.abs(bad - phi).max() > 1.0


def test_implicit_step_is_stable_where_explicit_euler_diverges():
    S = np.diag([40.0, 5.0])  # k_cl Gamma lambda_max(S) = 2e5 1/s: explicit Euler at 1 ms diverges
    phi = np.array([0.6, 0.4])
    b = S @ phi
    gamma = np.full(2, 0.5)
    implicit = explicit = np.zeros(2)
    for _ in range(50):
        implicit = update_law_step(implicit, 1e-3, gamma, np.zeros((2, 2)), np.zeros(2), 1e4, S, b)
        explicit = explicit + 1e-3 * 1e4 * gamma * (b - S @ explicit)
    np.testing.assert_allclose(implicit, phi, atol=1e-9)
    assert not np.all(np.abs(explicit - phi) < 1.0)


def test_estimate_stays_inside_its_bounds():
    # true L1 = 0.6 lies outside [0.05, 0.5]: the projection must hold the estimate at the bound
    settings = ControllerSettings(
        **{**PAPER_SETTINGS.__dict__, "bounds": ((0.05, 0.05), (0.5, 1.0))}
    )
    result = paper_experiment(duration=3.0, settings=settings).run()
    assert np.all(result.phi_hat >= np.array([0.05, 0.05]))
    assert np.all(result.phi_hat <= np.array([0.5, 1.0]))
    assert result.phi_hat[:, 0].max() == 0.5


def test_damped_solve_is_exact_when_well_conditioned_and_finite_when_singular():
    J = np.array([[1.0, 0.2], [0.1, 0.8]])
    rhs = np.array([0.3, -0.4])
    tau, sigma = damped_solve(J, rhs, 1e-3, 1e-2)
    np.testing.assert_allclose(J @ tau, rhs, atol=1e-14)
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])
    tau, sigma = damped_solve(singular, rhs, 1e-3, 1e-2)
    assert sigma < 1e-12 and np.all(np.isfinite(tau)) and np.abs(tau).max() < 1e3


def test_controller_rejects_initial_estimate_outside_bounds(planar):
    experiment = paper_experiment(duration=0.1)
    with pytest.raises(InvalidArgument, match="outside the bounds"):
        AdaptiveController(
            experiment.nominal,
            experiment.parameters,
            experiment.task,
            PAPER_SETTINGS,
            phi_initial=np.array([2.0, 0.2]),
        )


def test_time_must_increase():
    experiment = paper_experiment(duration=0.1)
    controller = experiment.controller()
    x = np.array([0.9, -0.3])
    controller.step(0.0, experiment.q0, x, x, np.zeros(2))
    with pytest.raises(InvalidArgument, match="time must increase"):
        controller.step(0.0, experiment.q0, x, x, np.zeros(2))


def test_experiment_validates_its_inputs(planar):
    experiment = paper_experiment(duration=0.1)
    with pytest.raises(InvalidArgument, match="rate"):
        Experiment(
            experiment.nominal,
            experiment.true_robot,
            experiment.parameters,
            experiment.task,
            experiment.trajectory,
            rate=0.0,
        )


@pytest.mark.parametrize(
    "field, value",
    [("min_excitation", -1.0), ("max_damping", np.nan), ("outlier_ratio", 0.5), ("window", 0.0)],
)
def test_invalid_settings_are_errors_naming_the_setting(field, value):
    with pytest.raises(InvalidArgument, match=field):
        ControllerSettings(**{field: value})


def test_a_run_shorter_than_one_control_period_is_an_error():
    with pytest.raises(InvalidArgument, match="shorter than one control period"):
        paper_experiment(duration=1e-4, rate=1000.0)
