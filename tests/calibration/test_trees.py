"""Trees: calibrating one arm of a two-arm torso must not move the other arm.

The fixture ``tests/data/test_two_arm_torso.urdf`` is a torso on a waist joint with two 3-joint
arms and a head camera. Only the left arm is perturbed and measured; the waist is locked, so the
waist's origin and the left shoulder's are one constant offset of the left tool. The combination
must go on the left shoulder (local to the left branch), not on the waist, which moves the right
arm and the head too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adaptkin.arms.pipeline import simulate_arm
from adaptkin.calibration.batch import priority_map
from adaptkin.calibration.identifiability import analyse, chain_parameter_names
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.calibration.report import write_identification
from adaptkin.model.branches import (
    branch_keys,
    end_links,
    off_branch_links,
    off_branch_motion,
    tree_configurations,
)
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

TORSO = Path(__file__).parents[1] / "data" / "test_two_arm_torso.urdf"
LEFT = ["left_j1", "left_j2", "left_j3"]


@pytest.fixture(scope="module")
def torso():
    nominal = Robot.from_urdf(TORSO)
    left = ParameterSet(nominal, ["left_*"])
    rng = np.random.default_rng(1)
    true = left.apply(nominal, left.nominal + 0.005 * rng.standard_normal(len(left)))
    task = Task.create(nominal, "left_tool", "x,y,z", LEFT, square=False)
    times = jittered_times(20.0, 50.0, seed=0)
    q = excitation(times, np.array([0.0, 0.3, -0.5]), 1.0, seed=1)
    clean = SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
    return nominal, true, task, simulate_log(true, task, times, q, clean)


def largest_difference(a: Robot, b: Robot, frame: str, configurations) -> float:
    return max(
        np.linalg.norm(a.frame_position(q, frame) - b.frame_position(q, frame))
        for q in configurations
    )


def test_end_links_and_what_a_shared_origin_moves(torso) -> None:
    nominal = torso[0]
    names = {nominal.model.frames[k].name for k in end_links(nominal)}
    assert names == {"head_camera", "left_tool", "right_tool"}
    parameters = ParameterSet(nominal, ["waist.x", "left_j1.x", "left_tool_joint.x"])
    assert off_branch_links(nominal, parameters.parameters[0], "left_tool") == [
        "head_camera",
        "right_tool",
    ]
    assert branch_keys(nominal, parameters.parameters, "left_tool").tolist() == [2, 0, 0]


def test_representatives_are_on_the_measured_branch(torso) -> None:
    nominal, _, task, _ = torso
    selection = ParameterSet(nominal, chain_parameter_names(nominal, "left_tool"))
    report = analyse(nominal, selection, task)
    assert not [n for n in report.base_parameters if n.startswith("waist")]
    assert {"waist.x", "waist.y", "waist.z"} <= set(report.unidentifiable)
    assert report.shared == {}


def test_a_shared_parameter_selected_alone_is_used_and_reported(torso) -> None:
    nominal, _, task, _ = torso
    selection = ParameterSet(nominal, ["waist.*", "left_j2.*", "left_j3.*"])
    report = analyse(nominal, selection, task)
    # x, y: nothing local can carry the shoulder's offset; z: left_j2.z can (along left_j1's axis)
    assert {"waist.x", "waist.y"} <= set(report.base_parameters)
    assert "waist.z" in report.unidentifiable
    assert report.shared == {n: ["head_camera", "right_tool"] for n in ("waist.x", "waist.y")}


def test_simulated_left_arm_calibration_leaves_the_right_arm_alone(torso) -> None:
    nominal, true, _, _ = torso
    simulation = simulate_arm(
        nominal, frame="left_tool", joints=",".join(LEFT), true_robot=true, duration=5.0
    )
    calibrated = simulation.setup.calibrated_robot(simulation.result.phi_final)
    configurations = tree_configurations(nominal, 40, seed=3)  # the waist moves too
    assert largest_difference(calibrated, true, "left_tool", configurations) < 1e-7
    assert largest_difference(calibrated, nominal, "right_tool", configurations) < 1e-12
    assert largest_difference(calibrated, nominal, "head_camera", configurations) < 1e-12
    assert simulation.off_branch == []


def test_identified_left_arm_leaves_the_right_arm_alone(torso) -> None:
    nominal, true, task, log = torso
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "left_tool"))
    ident = identify_from_log(nominal, parameters, task, log)
    calibrated = parameters.apply(nominal, ident.calibrated)
    streaming = parameters.apply(nominal, ident.streaming_completed)
    configurations = tree_configurations(nominal, 40, seed=3)
    assert largest_difference(calibrated, true, "left_tool", configurations) < 1e-9
    for model in (calibrated, streaming):
        assert largest_difference(model, nominal, "right_tool", configurations) < 1e-12
    assert ident.off_branch == []
    assert ident.summary()["off_branch"] == []


def test_a_knowingly_selected_shared_parameter_reports_what_else_moves(torso, tmp_path) -> None:
    nominal, true, task, log = torso
    parameters = ParameterSet(nominal, ["waist.*", "left_j2.*", "left_j3.*", "left_tool_joint.*"])
    ident = identify_from_log(nominal, parameters, task, log)
    calibrated = parameters.apply(nominal, ident.calibrated)
    moved = {m.link: m for m in ident.off_branch}
    assert set(moved) == {"head_camera", "right_tool"}
    # the waist carries the x, y of the left shoulder's offset (its z goes on left_j2.z, along
    # left_j1's axis): the right tool moves by exactly that
    shoulder = ParameterSet(nominal, ["left_j1.x", "left_j1.y"])
    offset = np.linalg.norm(shoulder.read(true.model) - shoulder.nominal)
    assert moved["right_tool"].max == pytest.approx(offset, rel=1e-6)
    expected = off_branch_motion(nominal, calibrated, "left_tool")
    assert [m.line() for m in expected] == [m.line() for m in ident.off_branch]
    summary = write_identification(ident, nominal, task, tmp_path, TORSO)
    assert [m["link"] for m in summary["off_branch"]] == [m.link for m in ident.off_branch]
    report = (tmp_path / "report.md").read_text()
    assert "## Other branches moved" in report and moved["right_tool"].line() in report


def test_priority_map_keeps_high_keys_unchanged_and_predictions_equal() -> None:
    rng = np.random.default_rng(0)
    A = rng.standard_normal((30, 3)) @ np.array(
        [[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0, 0, 0, 1.0]]
    )
    _, s, Vt = np.linalg.svd(A)
    basis = Vt[:3].T  # columns 0 and 1 only determined together
    dphi = basis @ rng.standard_normal(3)
    P = priority_map(basis, np.array([1, 0, 0, 0]))
    moved = P @ dphi
    np.testing.assert_allclose(A @ moved, A @ dphi, atol=1e-12)
    assert abs(moved[0]) < 1e-12
    # one class: the minimum-norm change, unchanged
    np.testing.assert_allclose(priority_map(basis, np.zeros(4, dtype=int)) @ dphi, dphi, atol=1e-12)
