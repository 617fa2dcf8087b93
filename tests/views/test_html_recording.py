"""The recorded static HTML renders in a headless browser with the ghost visible."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest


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
