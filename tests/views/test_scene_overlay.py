"""The scene says what it shows: legend, time, the ghost's error scale, a still image."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.exceptions import InvalidArgument


def test_error_scale_multiplies_the_ghost_error(paper_run):
    pytest.importorskip("meshcat")
    from adaptkin.views import ComparisonScene

    experiment, result = paper_run
    k = result.at(0.05)
    q, phi = result.q[k], result.phi_hat[k]
    tips = {}
    for scale in (1.0, 20.0):
        scene = ComparisonScene.from_experiment(experiment, error_scale=scale)
        poses = {path: T for path, T, _ in scene.poses(q, phi)}
        tips[scale] = poses["estimate/frame"][:3, 3]
        np.testing.assert_allclose(
            scene.shown(phi), experiment.phi_true + scale * (phi - experiment.phi_true)
        )
    true_tip = experiment.true_robot.frame_position(q, "ee_link")
    # the planar arm's tip is linear in the link lengths: its error scales by the same factor
    np.testing.assert_allclose(tips[20.0] - true_tip, 20 * (tips[1.0] - true_tip), atol=1e-12)
    assert np.linalg.norm(tips[1.0] - true_tip) > 1e-4
    with pytest.raises(InvalidArgument, match="error_scale"):
        ComparisonScene.from_experiment(experiment, error_scale=0.0)


def test_recorded_page_carries_legend_time_and_scale(paper_run, tmp_path):
    pytest.importorskip("meshcat")
    image_module = pytest.importorskip("PIL.Image")
    from adaptkin.views import find_browser, screenshot, static_html

    experiment, result = paper_run
    arms = (experiment.nominal, experiment.true_robot, experiment.parameters)
    page = static_html(result, *arms, play=False, still_time=0.5, error_scale=20.0)
    for text in ("true arm", "estimate (ghost), error x 20", "desired path", "measured path",
                 "ghost error &times; 20", 'id="adaptkin-time"', "t = 0.50 s"):  # fmt: skip
        assert text in page, text
    assert "error x" not in static_html(result, *arms)  # scale 1: nothing to say
    browser = find_browser()
    if browser is None:
        pytest.skip("no headless Chromium (apt-get install chromium-headless-shell)")
    html = tmp_path / "s.html"
    html.write_text(page, encoding="utf-8")
    shot = screenshot(html, tmp_path / "s.png", wait_ms=5000, browser=browser)
    pixels = np.asarray(image_module.open(shot).convert("RGB"), dtype=float)
    legend = pixels[15:60, 15:120]  # the overlay's light box over the blue background
    assert legend.mean() > 200 and pixels[400:, 600:].mean() < 200


def test_cli_still_writes_the_scene_at_that_time(tmp_path):
    pytest.importorskip("meshcat")
    from adaptkin.apps.cli import main
    from adaptkin.views import find_browser

    if find_browser() is None:
        pytest.skip("no headless Chromium (apt-get install chromium-headless-shell)")
    args = ["paper", "--duration", "0.5", "--rate", "200", "--no-plots", "--out", str(tmp_path)]
    done = CliRunner().invoke(main, [*args, "--still", "0.1", "--error-scale", "10"])
    assert done.exit_code == 0, done.output
    assert (tmp_path / "scene.png").read_bytes().startswith(b"\x89PNG")
    assert "t = 0.100 s" in done.output
    bad = CliRunner().invoke(main, [*args, "--still", "9"])
    assert bad.exit_code == 2 and "--still" in bad.output
