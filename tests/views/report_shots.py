"""What the report pages' browser tests share: the page rendered in headless Chromium, checked
not blank and with its warning box, and the share of the figures' orange (the calibrated
residuals) in an image."""

from __future__ import annotations

import colorsys
from pathlib import Path
from typing import Any

import numpy as np
import pytest


def orange_fraction(image: Any) -> float:
    """Fraction of ``image``'s pixels of the report figures' orange (``#E8590C``) hue."""
    target = colorsys.rgb_to_hsv(0xE8 / 255, 0x59 / 255, 0x0C / 255)[0]
    hsv = np.asarray(image.convert("HSV"), dtype=float) / 255.0
    d = np.abs(hsv[..., 0] - target)
    return float(np.mean((np.minimum(d, 1 - d) < 0.03) & (hsv[..., 1] > 0.5)))


def rendered_report(html: Path, png: Path) -> Any:
    """``html`` rendered by headless Chromium (1100 x 1400 px), as an RGB image, after checking
    that the page is not blank and shows its light yellow warning box at the top; skips the
    test without Chromium or Pillow."""
    pytest.importorskip("PIL.Image")
    from PIL import Image

    from adaptkin.views import find_browser, screenshot

    browser = find_browser()
    if browser is None:
        pytest.skip("no headless Chromium (apt-get install chromium-headless-shell)")
    shot = screenshot(html, png, size=(1100, 1400), wait_ms=2000, browser=browser)
    image = Image.open(shot).convert("RGB")
    pixels = np.asarray(image)
    assert len(np.unique(pixels.reshape(-1, 3) // 8, axis=0)) > 50, "the page looks blank"
    top = pixels[60:260].reshape(-1, 3).astype(int)
    yellow = np.mean((top[:, 0] > 240) & (top[:, 1] > 230) & (top[:, 2] < 215))
    assert yellow > 0.05, "no warning box at the top of the page"
    return image
