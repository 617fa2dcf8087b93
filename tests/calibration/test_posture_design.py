"""D-optimal posture design (calibration/posture_design.py) and self-collision."""

from __future__ import annotations

from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from adaptkin.arms.setup import chain_joints, load_robot
from adaptkin.calibration.posture_design import (
    _best_swap,
    candidate_postures,
    d_optimal_design,
    log_det,
)
from adaptkin.calibration.self_collision import SelfCollision
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.task import Task


def blocks(C: int, m: int, r: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(C, m, r)) * rng.uniform(0.2, 3.0, size=(1, 1, r))


def test_swap_ratio_equals_the_determinant_ratio() -> None:
    B = blocks(30, 3, 7, seed=0)
    chosen = np.array([0, 4, 8, 12, 16])
    gain, i, j = _best_swap([B], chosen)
    before = log_det(B[chosen])
    swapped = chosen.copy()
    swapped[i] = j
    assert gain == pytest.approx(log_det(B[swapped]) - before, rel=1e-9)
    best = max(
        log_det(B[np.where(np.arange(5) == a, b, chosen)])
        for a in range(5)
        for b in range(30)
        if b not in chosen
    )
    assert log_det(B[swapped]) == pytest.approx(best, rel=1e-12)


def test_design_beats_every_random_subset_and_its_greedy_start() -> None:
    B = blocks(60, 3, 8, seed=1)
    design = d_optimal_design(B, 4)
    assert len(set(design.indices.tolist())) == 4
    assert design.log_det >= design.greedy_log_det
    rng = np.random.default_rng(2)
    random_best = max(log_det(B[rng.choice(60, 4, replace=False)]) for _ in range(2000))
    assert design.log_det >= random_best


def test_design_finds_the_exhaustive_optimum_of_a_small_problem() -> None:
    B = blocks(14, 2, 4, seed=3)
    design = d_optimal_design(B, 3)
    optimum = max(log_det(B[list(c)]) for c in combinations(range(14), 3))
    assert design.log_det == pytest.approx(optimum, rel=1e-9)


def test_design_refuses_too_few_or_too_many_postures() -> None:
    B = blocks(10, 3, 8, seed=4)
    with pytest.raises(InvalidArgument, match="need 3 to 10 postures"):
        d_optimal_design(B, 2)
    with pytest.raises(InvalidArgument, match="need 3 to 10 postures"):
        d_optimal_design(B, 11)


@pytest.fixture(scope="module")
def ur5():  # type: ignore[no-untyped-def]
    robot = load_robot("ur5")
    task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
    return robot, task


def ur5_srdf(robot) -> Path:  # type: ignore[no-untyped-def]
    return Path(robot.package_dirs[0]) / "example-robot-data/robots/ur_description/srdf/ur5.srdf"


def test_self_collision_from_the_urdf_geometry(ur5) -> None:  # type: ignore[no-untyped-def]
    robot, task = ur5
    for checker in (SelfCollision(robot), SelfCollision(robot, ur5_srdf(robot))):
        assert checker.pairs > 0
        assert not checker.in_collision(task.configuration([0.0, -1.57, 0.0, -1.57, 0.0, 0.0]))
        # elbow folded back onto the upper arm
        assert checker.in_collision(task.configuration([0.0, -1.57, 3.1, 0.0, 0.0, 0.0]))
    checker = SelfCollision(robot, ur5_srdf(robot))
    Q = candidate_postures(robot, task, 200, seed=0, collision=checker)
    assert Q.shape == (200, robot.model.nq)
    assert checker.free(Q).all()
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert np.all((Q >= lower) & (Q <= upper))
    unchecked = candidate_postures(robot, task, 200, seed=0)
    assert not checker.free(unchecked).all()  # the filter removed something
