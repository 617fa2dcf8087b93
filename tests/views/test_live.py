"""The live view decimates its updates to its rate and leaves the run unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from counting_window import counting_window


def test_live_view_decimates_to_its_rate(paper_run):
    pytest.importorskip("meshcat")
    import meshcat

    from adaptkin.views import LiveView

    experiment, result = paper_run
    window = counting_window("measured")
    live = LiveView(experiment, meshcat.Visualizer(window=window), rate=10.0, speed=None)
    window.moves = 0
    rerun = experiment.run(callback=live)
    # one measured-marker move per 0.1 s of simulated time over 2 s: t = 0, 0.1, ..., 2.0
    assert window.moves == 21
    np.testing.assert_allclose(rerun.phi_hat, result.phi_hat)  # the view does not change the run
    assert len(live.measured) == 21
