"""Posture designs that add to postures already measured: the criterion is the whole set's, the
designs match brute force on small problems (D- and I-optimal), one posture is admissible when
the given ones determine everything, and ``plan_postures`` / ``adaptkin plan --given`` report
the given postures alone, the whole set and a random addition."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.frames_file import write_frames
from adaptkin.calibration.posture_design import d_optimal_design, log_det
from adaptkin.calibration.posture_i_optimal import i_optimal_design, i_value
from adaptkin.calibration.posture_plan import (
    evaluate_configurations,
    measurement_model,
    plan_postures,
    postures_csv,
)
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


def problem(seed: int, C: int = 14, m: int = 3, r: int = 7, given: int = 2):
    """Candidates' blocks, a weight and given blocks that leave a combination undetermined."""
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(C, m, r)) * rng.uniform(0.2, 2.0, size=(C, 1, 1))
    G = rng.normal(size=(given, m, r))
    G[:, :, -1] = 0.0  # the given postures do not see the last combination
    J = rng.normal(size=(40, 3, r)) * np.linspace(0.2, 3.0, r)
    return B, np.einsum("kmi,kmj->ij", J, J) / 40, G


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_augmented_d_optimal_design_is_the_brute_force_best_of_the_whole_set(seed):
    B, _, G = problem(seed)
    design = d_optimal_design(B, 2, given=G)
    whole = lambda idx: log_det(np.concatenate([G, B[list(idx)]]))  # noqa: E731
    assert design.log_det == pytest.approx(whole(design.indices), rel=1e-12)
    best = max(whole(pair) for pair in itertools.combinations(range(len(B)), 2))
    assert design.log_det == pytest.approx(best, rel=1e-9)
    # the design for the whole set is not the design from scratch
    alone = d_optimal_design(B, 3)
    assert design.log_det >= whole(alone.indices[:2]) - 1e-12


@pytest.mark.parametrize("seed", [0, 1])
def test_the_augmented_i_optimal_design_is_the_brute_force_best_of_the_whole_set(seed):
    B, W, G = problem(seed)
    design = i_optimal_design(B, W, 2, given=G)
    whole = lambda idx: i_value(np.concatenate([G, B[list(idx)]]), W)  # noqa: E731
    best = min(whole(pair) for pair in itertools.combinations(range(len(B)), 2))
    assert whole(design.indices) == pytest.approx(best, rel=1e-9)
    assert design.log_det == pytest.approx(
        log_det(np.concatenate([G, B[design.indices]])), rel=1e-12
    )


def test_one_posture_is_enough_when_the_given_ones_determine_everything():
    B, _, G = problem(3, given=4)
    G[:, :, -1] = 1.0  # now they see every combination
    design = d_optimal_design(B, 1, given=G)
    assert design.log_det == pytest.approx(
        max(log_det(np.concatenate([G, B[[k]]])) for k in range(len(B))), rel=1e-12
    )
    with pytest.raises(InvalidArgument, match="need 3 to 14 postures"):
        d_optimal_design(B, 1)  # 7 combinations, 3 rows a posture, none given
    with pytest.raises(InvalidArgument, match="given"):
        d_optimal_design(B, 2, given=G[:, :2])
    blind = np.zeros_like(G)
    B_blind = B.copy()
    B_blind[:, :, -1] = 0.0
    with pytest.raises(NotIdentifiable, match="with the given postures"):
        d_optimal_design(B_blind, 1, given=blind)


@pytest.fixture(scope="module")
def ur5():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    task = Task.create(robot, "tool0", "x,y,z", robot.one_dof_joint_names, square=False)
    model = measurement_model(robot, task, "full", base=True, marker=True)
    given = np.random.default_rng(4).uniform(-1.0, 1.0, (12, robot.model.nq))  # a narrow session
    return robot, task, model, given


def test_a_plan_that_adds_to_a_session_reports_the_session_the_whole_set_and_a_random_addition(
    ur5,
):
    robot, task, model, given = ur5
    plan = plan_postures(robot, task, model, 6, 1e-4, candidates=300, given=given)
    assert plan.given == 12 and plan.postures.shape == (6, 6)
    both = np.vstack([given, plan.configurations])
    whole = evaluate_configurations(robot, task, model, both, 1e-4)
    assert plan.prediction.held_out_rms == pytest.approx(whole.held_out_rms, rel=1e-9)
    alone = evaluate_configurations(robot, task, model, given, 1e-4)
    assert plan.given_prediction is not None
    assert plan.given_prediction.held_out_rms == pytest.approx(alone.held_out_rms, rel=1e-9)
    # six designed postures do better than six random ones, and both better than none
    assert plan.prediction.held_out_rms < plan.random_prediction.held_out_rms
    assert plan.random_prediction.held_out_rms < alone.held_out_rms
    assert plan.to_dict()["given_postures"] == 12
    with pytest.raises(InvalidArgument, match="given"):
        plan_postures(robot, task, model, 6, 1e-4, candidates=300, given=given[:, :3])


def test_plan_given_on_the_command_line(ur5, tmp_path):
    robot, task, _, given = ur5
    session = tmp_path / "session.csv"
    session.write_text(postures_csv(task.joints, np.array([task.active(q) for q in given])))
    frames = tmp_path / "frames.json"
    write_frames(frames, np.array([0.5, 0.0, 0.1]), np.array([0.0, 0.0, 0.3]), "tool0",
                 np.array([0.0, 0.05, 0.1]))  # fmt: skip
    common = ["plan", "--robot", "ur5", "--frame", "tool0", "--model", "full", "--base",
              "--marker", "--candidates", "300"]  # fmt: skip
    runner = CliRunner()
    args = ["--postures", "6", "--given", str(session), "--frames", str(frames), "--csv",
            str(tmp_path / "p.csv")]  # fmt: skip
    result = runner.invoke(main, [*common, *args])
    assert result.exit_code == 0, result.output
    assert "6 D-optimal postures added to the 12 given" in result.output
    assert "the 12 given postures alone: predicted held-out error" in result.output
    assert "a random addition" in result.output
    assert len((tmp_path / "p.csv").read_text().splitlines()) == 7
    result = runner.invoke(main, [*common, "--evaluate", str(session), "--given", str(session)])
    assert result.exit_code != 0 and "--given" in result.output
    write_frames(frames, np.zeros(3), np.zeros(3), "wrist_3_link", np.zeros(3))
    result = runner.invoke(main, [*common, "--postures", "6", "--frames", str(frames)])
    assert result.exit_code != 0 and "its marker is in 'wrist_3_link'" in result.output


def test_the_pseudo_bayesian_plan_adds_to_the_session_too(ur5):
    robot, task, model, given = ur5
    plan = plan_postures(robot, task, model, 6, 1e-4, candidates=200, given=given, prior=2)
    assert plan.prior_draws == 2 and plan.given == 12
    assert plan.prior_held_out_rms is not None and np.isfinite(plan.prior_held_out_rms)
    assert plan.given_prediction is not None
    assert plan.prediction.held_out_rms < plan.given_prediction.held_out_rms
