"""The prior scale's choice leaves out scales whose fits stopped at the Gauss-Newton step limit.

A fold fit that stopped short is not the estimate of its scale: its held-out figure depends on
where the iteration stopped. ``choose_prior_scale`` takes the lowest RMS among the scales whose
fits all converged, any scale when none did, and names what it left out; ``cross_validation``
counts the fold fits that stopped.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.geometric_cross_validation import (
    CrossValidation,
    choose_prior_scale,
    cross_validation,
)
from adaptkin.calibration.geometric_fit import FitSettings, predict
from adaptkin.calibration.geometric_identification import log_arrays
from adaptkin.io.logs import MeasurementLog


def test_a_scale_whose_fold_fits_stopped_short_is_left_out_and_named():
    scores = {
        None: CrossValidation(0.7e-3, 5, 5),
        10.0: CrossValidation(0.8e-3, 0, 5),
        3.0: CrossValidation(0.9e-3, 0, 5),
        1.0: CrossValidation(0.75e-3, 2, 5),
    }
    chosen, note = choose_prior_scale(scores)
    assert chosen == 10.0
    assert note is not None and "prior scale 10.0 chosen by cross-validation (0.8 mm)" in note
    assert "none (5 of 5 stopped, 0.7 mm)" in note and "1.0 (2 of 5 stopped, 0.75 mm)" in note


def test_the_lowest_wins_when_every_fit_converged_or_when_none_did():
    converged = {None: CrossValidation(0.9e-3, 0, 5), 10.0: CrossValidation(0.8e-3, 0, 5)}
    assert choose_prior_scale(converged) == (10.0, None)
    stopped = {None: CrossValidation(0.7e-3, 5, 5), 10.0: CrossValidation(0.8e-3, 1, 5)}
    assert choose_prior_scale(stopped) == (None, None)
    # a stopped scale that is not the lowest changes nothing and is not mentioned
    mixed = {None: CrossValidation(0.9e-3, 5, 5), 10.0: CrossValidation(0.8e-3, 0, 5)}
    assert choose_prior_scale(mixed, "the RMS on the prior log") == (10.0, None)


def test_cross_validation_counts_the_fold_fits_that_stopped(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    rng = np.random.default_rng(5)
    theta = rng.normal(0.0, 3e-3, geometry.size)
    angles = rng.uniform(-2.5, 2.5, (30, len(entry.joints)))
    log = MeasurementLog(np.arange(30.0), tuple(entry.joints), angles, ("x", "y", "z"),
                         np.zeros((30, 3)))  # fmt: skip
    q, _, _ = log_arrays(robot, log)
    x, _, _ = predict(geometry, theta, q)
    done = cross_validation(geometry, q, x, None, FitSettings())
    assert (done.stopped, done.fits) == (0, 5) and done.rms < 1e-9
    short = cross_validation(geometry, q, x, None, FitSettings(max_iterations=1))
    assert (short.stopped, short.fits) == (5, 5) and short.rms > done.rms
