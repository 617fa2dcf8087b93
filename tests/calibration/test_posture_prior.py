"""Pseudo-Bayesian posture design (calibration/posture_prior.py and the draws of
posture_design.d_optimal_design)."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.geometric_setup import perturbation
from adaptkin.arms.setup import chain_joints, load_robot
from adaptkin.calibration.information import (
    information_blocks,
    predict_accuracy,
    structural_columns,
)
from adaptkin.calibration.posture_design import (
    candidate_postures,
    d_optimal_design,
    mean_log_det,
)
from adaptkin.calibration.posture_plan import measurement_model, plan_postures
from adaptkin.calibration.posture_prior import (
    prior_blocks,
    prior_draws,
    prior_prediction,
    prior_std,
)
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.task import Task

NOISE = 1e-4


@pytest.fixture(scope="module")
def ur5() -> tuple:
    robot = load_robot("ur5")
    task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
    model = measurement_model(robot, task, "full", False, True)
    Q = candidate_postures(robot, task, 60, seed=5)
    return robot, task, model, Q


def test_one_draw_at_the_nominal_model_is_the_plain_design(ur5: tuple) -> None:
    robot, task, model, Q = ur5
    A = model.jacobians(Q)
    B = information_blocks(A, structural_columns(A), NOISE)
    blocks, columns = prior_blocks(model, np.zeros((1, model.geometry.size)), Q, NOISE)
    np.testing.assert_array_equal(columns[0], structural_columns(A))
    np.testing.assert_allclose(blocks[0], B, rtol=1e-12, atol=0.0)
    plain, averaged = d_optimal_design(B, 12, seed=3), d_optimal_design(blocks, 12, seed=3)
    np.testing.assert_array_equal(averaged.indices, plain.indices)
    assert averaged.log_det == pytest.approx(plain.log_det, rel=1e-12)
    held = Q[:20]
    nominal = predict_accuracy(model, Q[plain.indices], NOISE, held).held_out_rms
    under = prior_prediction(model, np.zeros((1, model.geometry.size)), Q[plain.indices],
                             NOISE, held)  # fmt: skip
    assert under == pytest.approx(nominal, rel=1e-12)


def test_draws_of_the_prior_identify_what_the_nominal_marker_hides(ur5: tuple) -> None:
    # the nominal marker sits on the last joint's axis; any true marker off it adds directions
    robot, task, model, Q = ur5
    nominal = len(structural_columns(model.jacobians(Q)))
    _, columns = prior_blocks(model, prior_draws(model, 5e-4, 5e-4, 3, seed=1), Q, NOISE)
    assert all(len(c) > nominal for c in columns)


def test_averaged_design_never_below_its_start_nor_a_random_set(ur5: tuple) -> None:
    robot, task, model, Q = ur5
    blocks, _ = prior_blocks(model, prior_draws(model, 5e-3, 5e-3, 3, seed=2), Q, NOISE)
    design = d_optimal_design(blocks, 12, seed=0, restarts=1)
    assert len(set(design.indices.tolist())) == 12
    assert design.log_det >= design.greedy_log_det
    assert design.log_det == pytest.approx(mean_log_det(blocks, design.indices), rel=1e-12)
    rng = np.random.default_rng(4)
    best_random = max(mean_log_det(blocks, rng.choice(60, 12, replace=False)) for _ in range(50))
    assert design.log_det >= best_random


def test_draws_are_seeded_apart_from_the_simulated_arms(ur5: tuple) -> None:
    robot, task, model, Q = ur5
    geometry = model.geometry
    draws = prior_draws(model, 5e-3, 5e-3, 4, seed=0)
    np.testing.assert_array_equal(draws, prior_draws(model, 5e-3, 5e-3, 4, seed=0))
    std = prior_std(geometry, 5e-3, 5e-3)
    # the simulated true arm of seed 0 has the prior's standard deviations but other values
    truth = perturbation(geometry, 5e-3, 5e-3, 0)
    expected = np.random.default_rng(0).standard_normal(geometry.size) * std
    np.testing.assert_allclose(truth, expected, rtol=1e-15, atol=0.0)
    assert not np.any(np.all(np.isclose(draws, truth[None]), axis=1))
    kinds = {p.kind: s for p, s in zip(geometry.parameters, std, strict=True) if p.unit == "m"}
    assert kinds["marker"] == pytest.approx(4 * 5e-3) and kinds["translation"] == 5e-3


def test_bad_prior_options_are_refused(ur5: tuple) -> None:
    robot, task, model, Q = ur5
    translations = measurement_model(robot, task, "translations")
    with pytest.raises(InvalidArgument, match="translation model is linear"):
        prior_draws(translations, 5e-3, 5e-3, 2)
    with pytest.raises(InvalidArgument, match="at least one draw"):
        prior_draws(model, 5e-3, 5e-3, 0)
    with pytest.raises(InvalidArgument, match="length"):
        prior_draws(model, -1e-3, 5e-3, 2)
    with pytest.raises(InvalidArgument, match="same candidates"):
        A = model.jacobians(Q)
        B = information_blocks(A, structural_columns(A), NOISE)
        d_optimal_design([B, B[:30]], 12)
    with pytest.raises(InvalidArgument, match="log det criterion"):
        plan_postures(robot, task, model, 12, NOISE, candidates=60, criterion="heldout", prior=2)
    with pytest.raises(InvalidArgument, match=">= 0"):
        plan_postures(robot, task, model, 12, NOISE, candidates=60, prior=-1)
