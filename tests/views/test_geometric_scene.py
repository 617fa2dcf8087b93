"""The full geometric model's scene: the ghost is the model at theta_hat, the truth at theta_true.

The run: the UR5's 6-D pose task, 2 s at 250 Hz without noise, estimating the base pose, the
marker and three chain parameters (two joint offsets, one origin translation), all identified by
the run (each reaches its true value to round-off), so that the ghost must coincide with the true
arm at the end; it starts at the nominal model (no registration of the base before the run).
"""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
from counting_window import counting_window

from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.model.robot import Robot
from adaptkin.views.geometric_run import geometric_run_result

PARAMS = [
    *(f"base.{a}" for a in ("x", "y", "z", "rx", "ry", "rz")),
    *(f"marker.{a}" for a in ("x", "y", "z")),
    "shoulder_lift_joint.offset",
    "elbow_joint.offset",
    "elbow_joint.y",
]


@pytest.fixture(scope="module")
def full_run():
    """(experiment, run, result) of the module docstring's run."""
    nominal = Robot.from_catalogue("ur5")
    # no registration before the run: the estimate starts at the nominal base, centimetres
    # off, so that the ghost visibly stands apart from the true arm at the start
    experiment = geometric_arm_experiment(
        nominal,
        None,
        "x,y,z,rx,ry,rz",
        None,
        params=PARAMS,
        duration=2.0,
        rate=250.0,
        registration_postures=0,
    )
    run = experiment.run()
    return experiment, run, geometric_run_result(experiment, run)


def test_the_run_identifies_every_parameter(full_run):
    _, run, _ = full_run
    assert np.abs(run.theta[0] - run.theta_true).max() > 0.01
    np.testing.assert_allclose(run.theta[-1], run.theta_true, atol=1e-9)


def test_ghost_marker_is_the_models_prediction_at_any_theta(full_run):
    pytest.importorskip("meshcat")
    from adaptkin.views.geometric_scene import GeometricScene

    experiment, _, _ = full_run
    geometry = experiment.geometry
    rng = np.random.default_rng(3)
    scene = GeometricScene.from_experiment(experiment, style="skeleton")
    for _ in range(3):
        theta = experiment.theta_true + rng.normal(0.0, 0.05, geometry.size)
        q = experiment.task.configuration(rng.uniform(-2.0, 2.0, experiment.task.n_joints))
        poses = {path: T for path, T, _ in scene.poses(q, theta)}
        x_hat, _ = geometry.measure(q, theta)
        x_true, _ = geometry.measure(q, experiment.theta_true)
        np.testing.assert_allclose(poses["markers/estimate"][:3, 3], x_hat, atol=1e-12)
        np.testing.assert_allclose(poses["markers/measured"][:3, 3], x_true, atol=1e-12)
        np.testing.assert_allclose(scene.tip(q), x_true, atol=1e-12)
        # the ghost's joints: robot_at(theta) placed at the estimated base pose
        ghost = geometry.robot_at(theta)
        base = geometry.base_pose(theta)
        import pinocchio as pin

        pin.forwardKinematics(ghost.model, ghost.data, q)
        for j in range(ghost.model.njoints):
            expected = base.act(ghost.data.oMi[j].translation)
            np.testing.assert_allclose(poses[f"estimate/joint_{j:02d}"][:3, 3], expected,
                                       atol=1e-12)  # fmt: skip


def test_error_scale_draws_the_scaled_error(full_run):
    pytest.importorskip("meshcat")
    from adaptkin.views.geometric_scene import GeometricScene

    experiment, run, _ = full_run
    geometry, truth = experiment.geometry, experiment.theta_true
    scene = GeometricScene.from_experiment(experiment, style="skeleton", error_scale=10.0)
    q, theta = run.q[5], run.theta[5]
    poses = {path: T for path, T, _ in scene.poses(q, theta)}
    x_scaled, _ = geometry.measure(q, truth + 10.0 * (theta - truth))
    np.testing.assert_allclose(poses["markers/estimate"][:3, 3], x_scaled, atol=1e-12)
    assert "error x 10" in scene.legend()[1][1]


def _animation_tracks(html: str) -> dict[str, np.ndarray]:
    """Node path -> positions (frames, 3) of the animation recorded in a page."""
    import umsgpack

    for blob in re.findall(r"base64,([A-Za-z0-9+/=]+)\"", html):
        command = umsgpack.unpackb(base64.b64decode(blob))
        if command["type"] == "set_animation":
            tracks = {}
            for entry in command["animations"]:
                position = next(t for t in entry["clip"]["tracks"] if t["name"] == ".position")
                path = entry["path"].removeprefix("/meshcat/adaptkin/")
                tracks[path] = np.array([key["value"] for key in position["keys"]])
            return tracks
    raise AssertionError("no animation in the page")


def test_full_model_html_ghost_differs_early_and_coincides_at_the_end(full_run, tmp_path):
    pytest.importorskip("meshcat")
    image_module = pytest.importorskip("PIL.Image")
    from adaptkin.views import GHOST_COLOR, find_browser, screenshot
    from adaptkin.views.geometric_scene import GeometricScene
    from adaptkin.views.html_recording import scene_html, write_text

    experiment, _, result = full_run
    page = write_text(scene_html(GeometricScene.from_experiment(experiment), result),
                      tmp_path / "scene.html")  # fmt: skip
    tracks = _animation_tracks(page.read_text())
    pairs = [(p, "true/" + p.split("/", 1)[1]) for p in tracks if p.startswith("estimate/")]
    pairs = [(ghost, true) for ghost, true in pairs if true in tracks]
    pairs.append(("markers/estimate", "markers/measured"))
    assert len(pairs) >= 5, sorted(tracks)  # the UR5's meshes on both arms, and the markers
    for ghost, true in pairs:
        gap = np.linalg.norm(tracks[ghost] - tracks[true], axis=1)
        assert gap[0] > 0.01, f"{ghost} starts on the true arm"
        assert gap[-1] < 1e-6, f"{ghost} ends {gap[-1]:.3g} m from the true arm"

    browser = find_browser()
    if browser is None:
        pytest.skip("no headless Chromium (apt-get install chromium-headless-shell)")
    from test_html_recording import _hue_fraction

    shot = screenshot(page, tmp_path / "scene.png", wait_ms=3000, browser=browser)
    image = image_module.open(shot).convert("RGB")
    assert len(np.unique(np.asarray(image).reshape(-1, 3) // 8, axis=0)) > 200, "blank page"
    assert _hue_fraction(image, GHOST_COLOR) > 0.002, "no orange ghost in the screenshot"


def test_live_view_follows_a_full_model_run(full_run):
    pytest.importorskip("meshcat")
    import meshcat

    from adaptkin.views import LiveView

    experiment, run, result = full_run
    window = counting_window("estimate")
    live = LiveView(experiment, meshcat.Visualizer(window=window), rate=10.0, speed=None)
    window.moves = 0
    rerun = experiment.run(callback=live)
    np.testing.assert_array_equal(rerun.theta, run.theta)  # the view does not change the run
    assert len(live.measured) == 21  # t = 0, 0.1, ..., 2.0
    assert window.moves > 21  # the ghost's nodes moved at each of those updates
    np.testing.assert_allclose(live.measured[-1], run.x[-1], atol=1e-12)  # noise-free marker
    live.finish(result)


def test_placement_copy_refuses_a_model_of_another_urdf():
    from adaptkin.exceptions import InvalidArgument
    from adaptkin.views.geometric_scene import PlacementCopy

    ur5, panda = Robot.from_catalogue("ur5"), Robot.from_catalogue("panda")
    with pytest.raises(InvalidArgument, match="source"):
        PlacementCopy(ur5.model, panda.model)


def test_a_compliant_arm_and_ghost_are_drawn_where_they_deflect():
    pytest.importorskip("meshcat")
    from adaptkin.views.geometric_scene import GeometricScene

    nominal = Robot.from_catalogue("ur5")
    true = {"shoulder_lift_joint": -4e-4, "elbow_joint": -2.5e-4}  # elbow's also estimated
    experiment = geometric_arm_experiment(
        nominal, None, "x,y,z,rx,ry,rz", None,
        params=[*PARAMS, "elbow_joint.compliance"], duration=0.1, rate=250.0,
        registration_postures=0, true_compliance=true,
    )  # fmt: skip
    geometry, truth = experiment.geometry, experiment.true_geometry
    scene = GeometricScene.from_experiment(experiment, style="skeleton")
    rng = np.random.default_rng(4)
    column = geometry.names.index("elbow_joint.compliance")
    for _ in range(3):
        theta = experiment.theta_true + rng.normal(0.0, 0.01, geometry.size)
        theta[column] = -1e-3
        q = experiment.task.configuration(rng.uniform(-2.0, 2.0, experiment.task.n_joints))
        poses = {path: T for path, T, _ in scene.poses(q, theta)}
        x_true, _ = truth.measure(q, experiment.theta_true)  # both compliances
        x_hat, _ = geometry.measure(q, theta)  # the estimated elbow compliance only
        np.testing.assert_allclose(poses["markers/measured"][:3, 3], x_true, atol=1e-12)
        np.testing.assert_allclose(scene.tip(q), x_true, atol=1e-12)
        np.testing.assert_allclose(poses["markers/estimate"][:3, 3], x_hat, atol=1e-12)
        assert np.linalg.norm(x_true - geometry.measure(q, experiment.theta_true)[0]) > 1e-3
