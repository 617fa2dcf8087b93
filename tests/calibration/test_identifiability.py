"""Properties of the identifiability analysis (base parameters from absolute positions)."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.setup import load_robot
from adaptkin.calibration.identifiability import (
    analyse,
    chain_parameter_names,
    random_configurations,
    stacked_regressor,
)
from adaptkin.exceptions import NotIdentifiable
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.task import Task


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def full_task(robot, frame="panda_hand", joints=None):
    joints = joints or [f"panda_joint{k}" for k in range(1, 8)]
    return Task.create(robot, frame, "x,y,z", joints, square=False)


def test_panda_ranks_match_the_ranks_docs_arms_states(panda) -> None:
    # docs/arms.md ("What is identified"): the 24 moving-joint translations of panda_hand, all 7
    # joints moving: rank 17 from positions, 14 from position differences.
    names = [f"panda_joint{k}.*" for k in range(1, 8)] + ["panda_joint8.*"]
    report = analyse(panda, ParameterSet(panda, names), full_task(panda))
    assert len(report.parameter_names) == 24
    assert (report.rank, report.rank_differences) == (17, 14)


def test_base_columns_are_independent_and_span_the_others(panda) -> None:
    parameters = ParameterSet(panda, chain_parameter_names(panda, "panda_hand"))
    task = full_task(panda)
    report = analyse(panda, parameters, task, samples=150, seed=3)
    A = stacked_regressor(panda, parameters, task, samples=150, seed=11)  # fresh samples
    A_b, A_r = A[:, report.base_index], A[:, report.other_index]
    assert np.linalg.matrix_rank(A_b) == report.rank == len(report.base_parameters)
    np.testing.assert_allclose(A_b @ report.combination, A_r, atol=1e-9)
    assert len(report.base_parameters) + len(report.unidentifiable) == len(parameters)


def test_model_with_identifiable_combinations_predicts_true_positions(panda) -> None:
    parameters = ParameterSet(panda, chain_parameter_names(panda, "panda_hand"))
    joints = ["panda_joint1", "panda_joint2", "panda_joint4"]
    task = full_task(panda, joints=joints)
    report = analyse(panda, parameters, task)
    rng = np.random.default_rng(0)
    phi_true = parameters.nominal + 0.005 * rng.standard_normal(len(parameters))
    truth = parameters.apply(panda, phi_true)
    beta = report.base_values(phi_true, parameters.nominal)
    equivalent = parameters.apply(panda, report.full_values(beta, parameters.nominal))
    for q in random_configurations(panda, task, 30, seed=5):
        np.testing.assert_allclose(
            equivalent.frame_position(q, "panda_hand"),
            truth.frame_position(q, "panda_hand"),
            atol=1e-12,
        )
    nominal_error = max(
        np.linalg.norm(
            panda.frame_position(q, "panda_hand") - truth.frame_position(q, "panda_hand")
        )
        for q in random_configurations(panda, task, 30, seed=5)
    )
    assert nominal_error > 1e-3  # the check above is not vacuous


def test_translation_along_a_revolute_axis_is_absorbed_by_its_neighbour(panda) -> None:
    # panda_joint2's origin z lies along panda_joint1's axis: indistinguishable from joint1.z
    parameters = ParameterSet(panda, ["panda_joint1.z", "panda_joint2.z"])
    report = analyse(panda, parameters, full_task(panda))
    assert report.rank == 1
    assert len(report.unidentifiable) == 1
    assert abs(abs(report.combination[0, 0]) - 1.0) < 1e-9


def test_base_translation_is_invisible_to_differences_only(panda) -> None:
    parameters = ParameterSet(panda, ["panda_joint1.x", "panda_joint1.y", "panda_joint1.z"])
    report = analyse(panda, parameters, full_task(panda))
    assert report.rank == 3
    assert report.rank_differences == 0


def test_chain_parameters_move_the_frame_and_others_do_not(panda) -> None:
    chain = set(chain_parameter_names(panda, "panda_hand"))
    every = ParameterSet(panda, ["*"])
    q = panda.neutral()
    base = panda.frame_position(q, "panda_hand")
    for k, name in enumerate(every.names):
        phi = every.nominal.copy()
        phi[k] += 0.01
        moved = every.apply(panda, phi).frame_position(q, "panda_hand")
        assert (np.linalg.norm(moved - base) > 1e-6) == (name in chain), name


def test_selecting_nothing_that_moves_the_frame_is_not_identifiable(panda) -> None:
    parameters = ParameterSet(panda, ["panda_finger_joint1.*"])
    with pytest.raises(NotIdentifiable, match="panda_finger_joint1"):
        analyse(panda, parameters, full_task(panda))


def test_report_is_reproducible_and_serialisable(panda) -> None:
    parameters = ParameterSet(panda, chain_parameter_names(panda, "panda_hand"))
    one = analyse(panda, parameters, full_task(panda), seed=4)
    two = analyse(panda, parameters, full_task(panda), seed=4)
    assert one.base_parameters == two.base_parameters
    summary = one.to_dict()
    assert summary["rank"] == one.rank and len(summary["combinations"]) == one.rank


def test_orientation_only_task_identifies_nothing() -> None:
    robot = load_robot("ur5")
    parameters = ParameterSet(robot, chain_parameter_names(robot, "tool0"))
    task = Task.create(robot, "tool0", "rx,ry,rz", robot.one_dof_joint_names[:3])
    with pytest.raises(NotIdentifiable, match="rx,ry,rz"):
        analyse(robot, parameters, task)


def test_only_measured_axes_count(panda) -> None:
    parameters = ParameterSet(panda, ["panda_joint1.x", "panda_joint1.y", "panda_joint1.z"])
    task = Task.create(panda, "panda_hand", "x,y", ["panda_joint1", "panda_joint2"])
    assert analyse(panda, parameters, task).rank == 2  # z of the base is not measured


def test_summary_lines_name_the_rank_every_combination_and_what_stays_nominal(panda) -> None:
    names = [f"panda_joint{k}.*" for k in range(1, 8)] + ["panda_joint8.*"]
    report = analyse(panda, ParameterSet(panda, names), full_task(panda))
    lines = report.lines()
    assert lines[0] == "rank 17 of 24 parameters; estimated:"
    assert lines[1:-1] == [f"  {text}" for text in report.combination_texts()]
    assert len(lines) == 17 + 2
    assert lines[-1] == "kept at nominal: " + ", ".join(report.unidentifiable)
