"""Encoder glitches (one joint off by 1 rad for one sample) under the default arm settings: the
gate is on, and a few glitches in a run or a log change the result by less than the noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.pipeline import prepare_simulation, run_simulation
from adaptkin.arms.setup import ARM_SETTINGS, load_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

GLITCHES = [(2.345, 2, 1.0), (5.5, 0, -1.0), (7.77, 4, 1.0)]


def test_the_default_arm_settings_gate_their_information():
    assert ARM_SETTINGS.information == "sum" and ARM_SETTINGS.outlier_ratio == 5.0


def _final_estimate(glitches, outlier_ratio=5.0) -> np.ndarray:
    setup = prepare_simulation(
        load_robot("ur3"), axes="x,y,z,rx,ry,rz", duration=10.0, rate=250.0, seed=4
    )
    experiment = setup.experiment
    experiment.settings = replace(experiment.settings, outlier_ratio=outlier_ratio)
    experiment.joint_glitches = glitches
    return run_simulation(setup).result.phi_final


@pytest.mark.slow
def test_encoder_glitches_in_a_run_leave_the_estimate_as_it_was():
    clean = _final_estimate([])
    glitched = _final_estimate(GLITCHES)
    assert np.abs(glitched - clean).max() < 1e-9
    # the same glitches without the gate: the sum keeps them (the test can fail)
    assert np.abs(_final_estimate(GLITCHES, None) - _final_estimate([], None)).max() > 1e-5


def test_encoder_glitches_in_a_log_change_the_calibration_by_less_than_the_noise():
    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    rng = np.random.default_rng(3)
    true_robot = parameters.apply(
        nominal, parameters.nominal + rng.normal(0, 2e-3, len(parameters))
    )
    task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
    times = jittered_times(20.0, 100.0, seed=1)
    q = excitation(times, np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0]), 1.0, seed=2)
    log = simulate_log(true_robot, task, times, q, SensorModel(outliers=0, dropout=0.0), seed=5)
    clean = identify_from_log(nominal, parameters, task, log)
    for k, (sample, joint) in enumerate([(300, 1), (901, 3), (1500, 0), (1777, 5)]):
        log.q[sample, joint] += 1.0 if k % 2 else -1.0
    glitched = identify_from_log(nominal, parameters, task, log)
    std = clean.absolute_fit.std
    determined = clean.absolute_fit.support > 0.999
    assert determined.sum() >= 5
    diff = np.abs(glitched.calibrated - clean.calibrated)[determined]
    assert np.all(diff < 0.2 * std[determined]), (diff / std[determined]).max()
    stream = np.abs(glitched.streaming_completed - clean.streaming_completed)[determined]
    assert np.all(stream < 0.2 * std[determined]), (stream / std[determined]).max()
    assert glitched.estimator.gate.rejected >= clean.estimator.gate.rejected + 4
