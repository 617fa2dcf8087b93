"""With the base estimated, a simulated full-model run starts from a registration of the tracker
frame (and the marker) on static postures, as a calibration of a real arm does, and the desired
path is planned through it.

Before, the controller started at the nominal base while the true base was drawn 10 x
``--perturb`` away, and the desired path, planned on the nominal, moved with the true base: on
the SO-ARM101 the run drove ``shoulder_lift`` to -4.70 rad (limits +-1.75; 10 s at 1 kHz).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.exceptions import InvalidArgument


def test_a_small_arm_stays_within_its_limits_and_starts_near_the_true_base():
    so101 = load_robot("so101")
    runs = {
        n: simulate_geometry(so101, None, "x,y,z", None, "full", True, True, duration=6.0,
                             rate=500.0, noise_std=1e-4, seed=0, registration_postures=n)
        for n in (0, 12)
    }  # fmt: skip
    assert runs[0].limit_excursions()  # the nominal start: the path moved with the true base
    assert not runs[12].limit_excursions()
    experiment = runs[12].experiment
    Q = random_configurations(so101, experiment.task, 100, 3)
    truth, start = experiment.theta_true, experiment.theta_initial
    nominal = held_out_rms(experiment.geometry, np.zeros_like(truth), truth, Q)
    assert held_out_rms(experiment.geometry, start, truth, Q) < 0.05 * nominal
    first = np.linalg.norm(runs[12].run.e[0])
    assert first < 0.1 * np.linalg.norm(runs[0].run.e[0])  # the path starts where the arm is
    held = runs[12].held_out
    assert held["online"] < 1.5 * held["batch"], held  # as good as the batch fit of the run
    assert "start" not in runs[0].held_out and held["start"] < 0.1 * held["nominal"]  # reported
    assert any("start (the tracker registration)" in line for line in runs[12].lines())


def test_a_start_in_the_controllers_parameters_converges_noise_free():
    # on the Z1 some joint-origin parameters are held (the base and the marker pivot first, so
    # the registration's own parameters are all estimated): the registration is expressed in
    # the estimated columns, the held ones at nominal
    z1 = load_robot("z1")
    experiment = geometric_arm_experiment(z1, None, "x,y,z", None, "full", True, True,
                                          duration=5.0, rate=500.0)  # fmt: skip
    held = [n for n in experiment.geometry.names if n not in experiment.estimated]
    assert held and not any(n.startswith(("base.", "marker.")) for n in held)
    start = experiment.theta_initial
    assert np.all(start[[experiment.geometry.names.index(n) for n in held]] == 0.0)
    run = experiment.run()
    Q = random_configurations(z1, experiment.task, 100, 3)
    g, truth = experiment.geometry, experiment.theta_true
    assert held_out_rms(g, run.theta[0], truth, Q) < 0.05 * held_out_rms(g, 0 * truth, truth, Q)
    assert held_out_rms(g, run.theta[-1], truth, Q) < 1e-6  # [m]


def test_an_initial_estimate_on_a_held_parameter_is_refused():
    experiment = geometric_arm_experiment(load_robot("z1"), None, "x,y,z", None, "full", True,
                                          True, duration=0.1, rate=100.0)  # fmt: skip
    held = next(n for n in experiment.geometry.names if n not in experiment.estimated)
    theta = np.zeros(experiment.geometry.size)
    theta[experiment.geometry.names.index(held)] = 1e-3
    with pytest.raises(InvalidArgument, match=held):
        dataclasses.replace(experiment, theta_initial=theta)
