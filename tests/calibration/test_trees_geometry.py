"""Trees with the full geometric model: calibrating one arm of a two-arm torso leaves the other
arm alone (``fit_geometry``, ``identify_geometry``, ``analyse_geometry``, ``simulate --model``).

The fixture is ``tests/data/test_two_arm_torso.urdf`` (see ``test_trees.py``). Only the left
arm's origins and joint offsets are perturbed (full model, 5 mm and 5 mrad); the left tool is
measured with the waist locked, so the waist's origin and offset move the left tool as the left
shoulder's do: the calibration must put every change on the left arm.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.calibration.geometric_identifiability import analyse_geometry, held_shared
from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.model.branches import geometry_branch_keys, off_branch_motion, tree_configurations
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, simulate_log

TORSO = Path(__file__).parents[1] / "data" / "test_two_arm_torso.urdf"
LEFT = "left_j1,left_j2,left_j3"


@pytest.fixture(scope="module")
def torso():
    nominal = Robot.from_urdf(TORSO)
    geometry = GeometricModel(nominal, "left_tool", preset_names(nominal, "left_tool", "full"))
    rng = np.random.default_rng(1)
    theta_true = np.array(
        [0.005 * rng.standard_normal() if n.startswith("left") else 0.0 for n in geometry.names]
    )
    task = Task.create(nominal, "left_tool", "x,y,z", LEFT, square=False)
    Q = random_configurations(nominal, task, 60, seed=2)  # the waist locked at 0
    x = geometry.linearize(theta_true).evaluate_many(Q)[0]
    return nominal, geometry, theta_true, task, Q, x


def largest_difference(a: Robot, b: Robot, frame: str) -> float:
    configurations = tree_configurations(a, 40, seed=3)  # every joint moves, the waist too
    return max(
        float(np.linalg.norm(a.frame_position(q, frame) - b.frame_position(q, frame)))
        for q in configurations
    )


def test_geometry_keys_count_the_other_branches_below_each_joint(torso) -> None:
    nominal, geometry = torso[:2]
    names = geometry.names + ["base.x", "marker.z"]
    parameters = GeometricModel(nominal, "left_tool", names).parameters
    keys = dict(zip(names, geometry_branch_keys(nominal, parameters, "left_tool"), strict=True))
    assert keys["waist.x"] == keys["waist.offset"] == 2  # right_tool and head_camera
    assert {keys[n] for n in names if n.startswith("left")} == {0}
    assert keys["base.x"] == keys["marker.z"] == 0


def test_fit_puts_every_change_on_the_measured_arm(torso) -> None:
    nominal, geometry, theta_true, _, Q, x = torso
    fit = fit_geometry(geometry, Q, x)
    assert not [geometry.names[k] for k in fit.identified if geometry.names[k].startswith("w")]
    calibrated, true = geometry.robot_at(fit.theta), geometry.robot_at(theta_true)
    assert largest_difference(calibrated, true, "left_tool") < 1e-9
    assert largest_difference(calibrated, nominal, "right_tool") < 1e-9
    assert largest_difference(calibrated, nominal, "head_camera") < 1e-9


def test_identifiability_names_the_waist_dependent(torso) -> None:
    nominal, geometry, _, task, Q, _ = torso
    report = analyse_geometry(geometry, Q)
    assert not [n for n in report.base_parameters if n.startswith("waist")]
    assert {"waist.x", "waist.y", "waist.z", "waist.offset"} <= set(report.dependent)
    assert set(held_shared(geometry, Q)) == {n for n in geometry.names if n.startswith("waist")}


def _log(torso):
    nominal, geometry, theta_true, task, Q, _ = torso
    times = np.arange(len(Q)) * 1.0
    true = geometry.robot_at(theta_true)
    clean = SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
    return simulate_log(true, task, times, Q[:, list(task.q_indices)], clean)


def test_identified_geometry_reports_no_other_branch_moved(torso) -> None:
    nominal, geometry, theta_true = torso[:3]
    ident = identify_geometry(
        nominal, "left_tool", _log(torso), "full", base=False, marker=False,
        prior_scales=(None,), compare=False,
    )  # fmt: skip
    calibrated = geometry.robot_at(ident.fit.theta)
    assert largest_difference(calibrated, geometry.robot_at(theta_true), "left_tool") < 1e-9
    assert largest_difference(calibrated, nominal, "right_tool") < 1e-9
    assert ident.off_branch == [] and ident.summary()["off_branch"] == []


def test_a_selected_shared_origin_is_used_and_reported(torso) -> None:
    nominal, geometry, theta_true = torso[:3]
    names = ["waist.x", "waist.y", "left_j2.*", "left_j3.*", "left_tool_joint.*"]
    ident = identify_geometry(
        nominal, "left_tool", _log(torso), params=names, prior_scales=(None,), compare=False
    )
    moved = {m.link: m for m in ident.off_branch}
    assert set(moved) == {"head_camera", "right_tool"}
    expected = off_branch_motion(nominal, ident.geometry.robot_at(ident.fit.theta), "left_tool")
    assert [m.line() for m in expected] == [m.line() for m in ident.off_branch]
    assert any("other branch moved: right_tool" in line for line in ident.lines())


def test_simulated_full_model_leaves_the_right_arm_alone(torso) -> None:
    nominal = torso[0]
    simulation = simulate_geometry(
        nominal, "left_tool", "x,y,z", LEFT, "full", duration=2.0, rate=250.0, batch=False,
        params=["waist.*", "left_*"],
    )  # fmt: skip
    held = simulation.summary["held"]
    # the shared parameters the left arm's task leaves dependent are held (with the left arm's
    # own dependent columns: the controller estimates the identified columns only)
    geometry = simulation.experiment.geometry
    shared = held_shared(
        geometry, random_configurations(nominal, simulation.experiment.task, 200, 0)
    )
    assert shared and all(n.startswith("waist") for n in shared) and set(shared) <= set(held)
    assert np.all(simulation.run.theta[:, [geometry.names.index(n) for n in held]] == 0.0)
    calibrated = geometry.robot_at(simulation.run.theta_final)
    assert largest_difference(calibrated, nominal, "right_tool") < 1e-9
    assert simulation.off_branch == []
