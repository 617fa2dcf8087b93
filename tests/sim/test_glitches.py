"""Tracker glitches in a simulated run: seeded, at the given rate and size, apart from the noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.presets import paper_experiment


def test_glitches_hit_the_given_fraction_of_samples_with_their_size() -> None:
    clean = paper_experiment(duration=2.0, rate=500.0)
    glitched = replace(clean, glitch_rate=0.05, glitch_size=0.01)
    offsets = glitched.glitches(1001, 2)
    assert offsets is not None
    sizes = np.linalg.norm(offsets, axis=1)
    hit = sizes > 0
    assert 0.03 < hit.mean() < 0.07
    assert sizes[hit].min() >= 0.01 and sizes[hit].max() <= 0.03
    np.testing.assert_array_equal(offsets, glitched.glitches(1001, 2))  # seeded


def test_a_run_with_glitches_measures_the_clean_run_plus_the_glitches() -> None:
    clean = paper_experiment(duration=0.2, rate=250.0, noise_std=1e-4, seed=3)
    glitched = replace(clean, glitch_rate=0.2)
    a, b = clean.run(), glitched.run()
    offsets = glitched.glitches(a.t.size, 2)
    assert offsets is not None and (np.abs(offsets).sum(axis=1) > 0).sum() >= 5
    # the first sample's measurement is taken before any command: same noise, plus the glitch
    np.testing.assert_allclose(b.x[0], a.x[0] + offsets[0], rtol=0, atol=1e-15)
    assert clean.glitches(a.t.size, 2) is None


@pytest.mark.parametrize(("field", "value"), [("glitch_rate", 1.0), ("glitch_size", -1.0)])
def test_bad_glitch_settings_are_refused(field: str, value: float) -> None:
    with pytest.raises(InvalidArgument, match=field):
        replace(paper_experiment(duration=0.1), **{field: value})
