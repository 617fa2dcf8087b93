"""The run that the views' tests draw: 2 s of the paper's case at 200 Hz."""

from __future__ import annotations

import pytest

from adaptkin.sim.presets import paper_experiment


@pytest.fixture(scope="session")
def paper_run():
    """(experiment, result): the paper's 2-link arm, 2 s at 200 Hz."""
    experiment = paper_experiment(duration=2.0, rate=200.0)
    return experiment, experiment.run()
