"""I-optimal posture exchange: the Woodbury swap formula against direct evaluation, the best swap
against brute force, local optimality, and the refinement of the D-optimal design."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.calibration.posture_design import d_optimal_design
from adaptkin.calibration.posture_i_optimal import (
    _best_swap,
    held_out_weight,
    i_optimal_design,
    i_optimal_exchange,
    i_value,
)
from adaptkin.exceptions import InvalidArgument


def _problem(seed: int, C: int = 50, m: int = 3, r: int = 7):
    rng = np.random.default_rng(seed)
    # blocks of uneven size, and a weight that favours some directions: D and I differ
    B = rng.normal(size=(C, m, r)) * rng.uniform(0.2, 2.0, size=(C, 1, 1))
    J = rng.normal(size=(40, 3, r)) * np.linspace(0.2, 3.0, r)
    return B, np.einsum("kmi,kmj->ij", J, J) / 40


def _swapped(chosen: np.ndarray, i: int, j: int) -> np.ndarray:
    out = chosen.copy()
    out[i] = j
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_the_best_swap_is_the_brute_force_one_and_its_decrease_is_exact(seed):
    B, W = _problem(seed)
    chosen = np.arange(6)
    decrease, i, j = _best_swap(B, W, chosen)
    before = i_value(B[chosen], W)
    assert decrease == pytest.approx(before - i_value(B[_swapped(chosen, i, j)], W), rel=1e-9)
    brute = max(
        before - i_value(B[_swapped(chosen, a, b)], W)
        for a in range(len(chosen))
        for b in range(len(chosen), B.shape[0])
    )
    assert decrease == pytest.approx(brute, rel=1e-9)


def test_the_exchange_lowers_the_criterion_to_a_local_optimum():
    B, W = _problem(2)
    start = np.arange(5, 13)
    chosen, value, swaps = i_optimal_exchange(B, W, start)
    assert swaps > 0 and value < i_value(B[start], W)
    assert value == pytest.approx(i_value(B[chosen], W))
    assert len(set(chosen.tolist())) == len(chosen)
    for a in range(len(chosen)):  # no single swap improves it further
        for b in sorted(set(range(B.shape[0])) - set(chosen.tolist())):
            assert i_value(B[_swapped(chosen, a, b)], W) >= value * (1 - 1e-7)


def test_the_i_optimal_design_is_no_worse_than_the_d_optimal_one_on_its_criterion():
    B, W = _problem(3)
    d = d_optimal_design(B, 8)
    i = i_optimal_design(B, W, 8, restarts=2)
    assert i_value(B[i.indices], W) <= i_value(B[d.indices], W) * (1 + 1e-12)
    assert i.greedy_log_det == pytest.approx(d.greedy_log_det)  # refined from the D design


def test_the_weight_is_the_mean_position_information_and_bad_input_is_refused():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(10, 6, 5))  # three position rows, three orientation rows
    W = held_out_weight(A, np.array([0, 2, 4]), orientation_rows=3)
    J = A[:, :3][:, :, [0, 2, 4]]
    np.testing.assert_allclose(W, sum(j.T @ j for j in J) / 10)
    B, W = _problem(5)
    with pytest.raises(InvalidArgument, match="W"):
        i_optimal_exchange(B, W[:3, :3], np.arange(6))
    with pytest.raises(InvalidArgument, match="start"):
        i_optimal_exchange(B, W, np.arange(2))  # 2 postures x 3 rows < 7 combinations


def test_plan_postures_by_the_held_out_criterion_lowers_its_own_criterion_on_a_ur5():
    from adaptkin.arms.setup import chain_joints, load_robot
    from adaptkin.calibration.information import information_blocks, structural_columns
    from adaptkin.calibration.posture_design import candidate_postures
    from adaptkin.calibration.posture_plan import measurement_model, plan_postures
    from adaptkin.model.task import Task

    robot = load_robot("ur5")
    task = Task.create(robot, "tool0", "x,y,z", chain_joints(robot, "tool0"), square=False)
    model = measurement_model(robot, task)
    plans = {
        c: plan_postures(robot, task, model, 8, 1e-4, candidates=150, criterion=c)
        for c in ("logdet", "heldout")
    }
    A = model.jacobians(candidate_postures(robot, task, 150, 0))
    columns = structural_columns(A)
    B, W = information_blocks(A, columns, 1e-4), held_out_weight(A, columns)
    values = {c: i_value(B[p.design.indices], W) for c, p in plans.items()}
    assert values["heldout"] <= values["logdet"] * (1 + 1e-12)
    with pytest.raises(InvalidArgument, match="criterion"):
        plan_postures(robot, task, model, 8, 1e-4, candidates=150, criterion="trace")
