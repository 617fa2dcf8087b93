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
    separation,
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


def scored(rms_squares, kind="interleaved"):
    """A CrossValidation from per-fold squared errors [m^2]."""
    squares = tuple(np.asarray(f, dtype=float) for f in rms_squares)
    rms = float(np.sqrt(np.mean(np.concatenate(squares))))
    return CrossValidation(rms, 0, len(squares), squares, kind)


def test_a_choice_the_folds_hardly_separate_is_said_to_be_marginal():
    rng = np.random.default_rng(0)
    base = [rng.uniform(1e-6, 2e-6, 8) for _ in range(5)]  # [m^2], 40 observations
    # clearly worse on every observation: separated, nothing to say
    worse = [b + 1e-6 for b in base]
    assert choose_prior_scale({3.0: scored(base), 10.0: scored(worse)}) == (3.0, None)
    assert separation(scored(base), scored(worse)) > 100
    # worse on average by less than the spread of the per-observation differences: marginal
    noisy = [b + rng.normal(2e-8, 5e-7, b.size) for b in base]
    chosen, note = choose_prior_scale({3.0: scored(base), 10.0: scored(noisy)})
    assert chosen == 3.0 and note is not None
    assert "hardly separates prior scale 3.0" in note and "per-observation" in note
    assert "--prior-log" in note
    z = separation(scored(base), scored(noisy))
    assert 0 <= z < 2 and f"{z:.2g} standard errors" in note
    # identical predictions: no choice to doubt
    assert separation(scored(base), scored(base)) == float("inf")
    # within 1 % of each other (both at the noise floor, say): alike, whatever the spread
    close = [b + rng.normal(1e-9, 5e-7, b.size) for b in base]
    assert separation(scored(base), scored(close)) < 2
    assert choose_prior_scale({3.0: scored(base), 10.0: scored(close)}) == (3.0, None)


def test_a_motion_pairs_the_folds_not_its_correlated_samples():
    rng = np.random.default_rng(1)
    base = [rng.uniform(1e-6, 2e-6, 200) for _ in range(5)]
    # every sample of a fold shifted alike (one fold's fit): per sample it looks decisive,
    # per fold it is one unit of five
    shifted = [b + shift for b, shift in zip(base, (3e-7, -2e-7, 4e-7, -3e-7, 2e-7), strict=True)]
    per_sample = separation(scored(base), scored(shifted))
    per_fold = separation(scored(base, "blocked"), scored(shifted, "blocked"))
    assert per_sample > 2 > per_fold
    chosen, note = choose_prior_scale({None: scored(base, "blocked"),
                                       1.0: scored(shifted, "blocked")})  # fmt: skip
    assert chosen is None and "per-fold differences" in note
