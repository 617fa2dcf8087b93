"""The two-robot scene: the ghost follows the estimate; a meshed arm gets a collision ghost."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


def test_ghost_link_lengths_follow_the_estimate(paper_run):
    pytest.importorskip("meshcat")
    from adaptkin.views import ComparisonScene

    experiment, result = paper_run
    scene = ComparisonScene.from_experiment(experiment)
    q = result.q[0]
    phi = np.array([0.25, 0.35])
    poses = {path: (T, s) for path, T, s in scene.poses(q, phi)}
    # ghost cylinders: joint1 -> joint2 has length L1 = joint2.x, joint2 -> ee_link L2 = ee_joint.x
    assert poses["estimate/link_joint2"][1][1] == pytest.approx(phi[0], abs=1e-12)
    assert poses["estimate/link_to_frame"][1][1] == pytest.approx(phi[1], abs=1e-12)
    assert poses["true/link_joint2"][1][1] == pytest.approx(0.6, abs=1e-12)
    assert poses["true/link_to_frame"][1][1] == pytest.approx(0.4, abs=1e-12)
    # the ghost's task-frame sphere is where the estimated model puts the end effector
    estimate = experiment.parameters.apply(experiment.nominal, phi)
    tip = estimate.frame_position(q, "ee_link")
    np.testing.assert_allclose(poses["estimate/frame"][0][:3, 3], tip, atol=1e-12)
    # the measured marker is the true arm's end effector
    true_tip = experiment.true_robot.frame_position(q, "ee_link")
    np.testing.assert_allclose(poses["markers/measured"][0][:3, 3], true_tip, atol=1e-12)


def test_panda_scene_uses_meshes_and_collision_ghost():
    pytest.importorskip("meshcat")
    import importlib.metadata

    from adaptkin.model.parameters import ParameterSet
    from adaptkin.model.robot import Robot
    from adaptkin.views import ComparisonScene

    robots = Path(
        str(
            importlib.metadata.distribution("example-robot-data").locate_file(
                "cmeel.prefix/share/example-robot-data/robots"
            )
        )
    )
    nominal = Robot.from_urdf(robots / "panda_description/urdf/panda.urdf", [robots.parents[1]])
    parameters = ParameterSet(nominal, ["panda_joint4.*"])
    phi = parameters.nominal + np.array([0.05, 0.0, 0.0])
    true_robot = parameters.apply(nominal, phi)
    scene = ComparisonScene(nominal, true_robot, parameters, "panda_hand")
    assert scene.true_arm.parts and scene.ghost.parts
    assert all(p.material is not None for p in scene.ghost.parts)  # colour applies: STL
    assert not scene.ghost.segments
    q = nominal.neutral()
    poses = {path: T for path, T, _ in scene.poses(q, phi)}
    # with the true values the ghost's link meshes sit exactly on the true arm's collision frames
    for part in scene.ghost.parts:
        frame = nominal.model.frames[part.frame].name
        expected = true_robot.frame_pose(q, frame).homogeneous
        np.testing.assert_allclose(poses[f"estimate/{part.name}"], expected, atol=1e-12)
