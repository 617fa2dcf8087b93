"""A run as an animation: one key per frame, the ghost changing; paths of a pose task."""

from __future__ import annotations

import numpy as np
import pytest


def test_animation_has_one_key_per_frame_and_changing_ghost(paper_run):
    pytest.importorskip("meshcat")
    from adaptkin.views import ComparisonScene, animation

    experiment, result = paper_run
    scene = ComparisonScene.from_experiment(experiment)
    anim = animation(scene, result, fps=20.0)
    clips = {"/".join(path.entries[2:]): clip for path, clip in anim.clips.items()}
    link = clips["estimate/link_joint2"]
    lengths = np.array([v[1] for v in link.tracks["scale"].values])
    assert len(lengths) == len(np.arange(0.0, result.t[-1] + 1e-9, 1 / 20.0))
    np.testing.assert_allclose(lengths[0], result.phi_hat[0, 0], atol=1e-12)
    np.testing.assert_allclose(lengths[-1], result.phi_hat[-1, 0], atol=1e-12)
    assert np.ptp(lengths) > 0.3  # the estimate moves from 0.2 m towards 0.6 m
    true_lengths = np.array([v[1] for v in clips["true/link_joint2"].tracks["scale"].values])
    np.testing.assert_allclose(true_lengths, 0.6, atol=1e-12)


def test_scene_of_a_pose_task_draws_the_position_rows_only():
    """A 6-D pose task (orientation axes rx, ry, rz) must not break the paths of the scene."""
    pytest.importorskip("meshcat")
    import meshcat

    from adaptkin.arms.setup import arm_experiment, load_robot
    from adaptkin.views import ComparisonScene, LiveView
    from adaptkin.views.html_recording import RecordingWindow
    from adaptkin.views.run_animation import end_effector_paths, frame_indices

    setup = arm_experiment(
        load_robot("ur5"), axes="x,y,z,rx,ry,rz", duration=0.1, rate=100.0, samples=20
    )
    experiment = setup.experiment
    result = experiment.run()
    scene = ComparisonScene.from_experiment(experiment)
    idx = frame_indices(result, fps=50.0)
    desired, measured = end_effector_paths(scene, result, idx)
    assert desired.shape == measured.shape == (len(idx), 3)
    np.testing.assert_allclose(desired, result.x_desired[idx, :3], atol=1e-12)
    live = LiveView(experiment, meshcat.Visualizer(window=RecordingWindow()), speed=None)
    assert live.desired_path.shape[1] == 3
    live(0.0, result.q[0], result.phi_hat[0])
    assert len(live.measured) == 1
