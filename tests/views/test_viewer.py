"""Meshcat views: the scene's geometry follows the estimate, the HTML renders in a browser,
and the core works without meshcat."""

from __future__ import annotations

import colorsys
import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptkin.exceptions import MissingExtra
from adaptkin.sim.presets import paper_experiment


@pytest.fixture(scope="module")
def paper_run():
    experiment = paper_experiment(duration=2.0, rate=200.0)
    return experiment, experiment.run()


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


def _hue_fraction(image, rgb: int, hue_tol: float = 0.04) -> float:
    """Fraction of saturated pixels whose hue is within ``hue_tol`` of the colour's hue."""
    target = colorsys.rgb_to_hsv(*(((rgb >> s) & 0xFF) / 255 for s in (16, 8, 0)))[0]
    hsv = np.asarray(image.convert("HSV"), dtype=float) / 255.0
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    d = np.abs(h - target)
    d = np.minimum(d, 1 - d)
    return float(np.mean((d < hue_tol) & (s > 0.35) & (v > 0.25)))


def test_static_html_renders_with_the_ghost_in_a_headless_browser(paper_run, tmp_path):
    pytest.importorskip("meshcat")
    image_module = pytest.importorskip("PIL.Image")
    from adaptkin.views import GHOST_COLOR, find_browser, screenshot, write_html

    browser = find_browser()
    if browser is None:
        pytest.skip("no headless Chromium (apt-get install chromium-headless-shell)")
    experiment, result = paper_run
    html = write_html(
        result,
        experiment.nominal,
        experiment.true_robot,
        experiment.parameters,
        tmp_path / "s.html",
    )
    text = html.read_text()
    assert "<script" in text and "http://" not in text.split("</script>")[-1]
    png = screenshot(html, tmp_path / "shot.png", wait_ms=8000, browser=browser)
    image = image_module.open(png).convert("RGB")
    pixels = np.asarray(image).reshape(-1, 3)
    colours = np.unique(pixels // 8, axis=0)
    assert len(colours) > 200, "the screenshot looks blank"
    assert pixels.std(axis=0).max() > 10
    assert _hue_fraction(image, GHOST_COLOR) > 0.002, "no orange ghost in the screenshot"


def test_viewer_without_meshcat_raises_missing_extra(monkeypatch, paper_run):
    experiment, result = paper_run
    for name in [m for m in sys.modules if m == "meshcat" or m.startswith("meshcat.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "meshcat", None)
    import adaptkin.views.html_recording as html_recording

    html_recording = importlib.reload(html_recording)
    with pytest.raises(MissingExtra) as info:
        html_recording.write_html(
            result, experiment.nominal, experiment.true_robot, experiment.parameters, "x.html"
        )
    assert info.value.extra == "viewer"
    assert "adaptkin[viewer]" in str(info.value)


def test_core_and_cli_do_not_import_meshcat(tmp_path):
    code = (
        "import sys; sys.modules['meshcat'] = None\n"
        "import adaptkin, adaptkin.apps.cli, adaptkin.sim.experiment\n"
        "import adaptkin.views\n"
        "from adaptkin.apps.cli import main\n"
        "main(['paper', '--duration', '0.2', '--rate', '200', '--no-plots',"
        f" '--out', r'{tmp_path}'], standalone_mode=False)\n"
        "assert sys.modules['meshcat'] is None\n"
    )
    src = Path(__file__).resolve().parents[2] / "src"
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "run.npz").is_file()


def test_cli_view_without_meshcat_names_the_extra(tmp_path):
    code = (
        "import sys; sys.modules['meshcat'] = None\n"
        "from adaptkin.apps.cli import main\n"
        "main(['paper', '--duration', '0.2', '--rate', '200', '--no-plots',"
        f" '--out', r'{tmp_path}', '--html', r'{tmp_path / 's.html'}'])\n"
    )
    src = Path(__file__).resolve().parents[2] / "src"
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(src), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode != 0
    assert not (tmp_path / "run.npz").exists()  # failed before simulating
    assert "MissingExtra" in done.stderr and "adaptkin[viewer]" in done.stderr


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


def test_live_view_decimates_to_its_rate(paper_run):
    pytest.importorskip("meshcat")
    import meshcat

    from adaptkin.views import LiveView
    from adaptkin.views.html_recording import RecordingWindow

    class CountingWindow(RecordingWindow):
        def __init__(self):
            super().__init__()
            self.moves = 0

        def send(self, command):
            if type(command).__name__ == "SetTransform" and "measured" in command.path.lower():
                self.moves += 1
            super().send(command)

    experiment, result = paper_run
    window = CountingWindow()
    live = LiveView(experiment, meshcat.Visualizer(window=window), rate=10.0, speed=None)
    window.moves = 0
    rerun = experiment.run(callback=live)
    # one measured-marker move per 0.1 s of simulated time over 2 s: t = 0, 0.1, ..., 2.0
    assert window.moves == 21
    np.testing.assert_allclose(rerun.phi_hat, result.phi_hat)  # the view does not change the run
    assert len(live.measured) == 21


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
