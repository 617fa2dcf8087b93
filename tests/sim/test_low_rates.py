"""Low control and log rates: the window follows the sample period (two periods at least), so
windows and absolute points form at 10 Hz; a 1 Hz log still feeds the streaming estimator."""

from __future__ import annotations

import numpy as np
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.pipeline import prepare_simulation, simulate_arm
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.estimation.windows import WINDOW_PERIODS, window_for_period
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.presets import paper_experiment
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log


def test_the_window_is_two_sample_periods_at_least():
    assert WINDOW_PERIODS == 2
    assert window_for_period(0.01, 1e-3) == 0.01  # 1 kHz: unchanged (bit-identical runs)
    assert window_for_period(0.01, 0.1) == 0.2
    assert window_for_period(0.5, 0.1) == 0.5
    assert window_for_period(0.01, float("nan")) == 0.01


def test_a_ur5_pose_task_at_10_hz_ends_near_the_truth():
    simulation = simulate_arm(load_robot("ur5"), axes="x,y,z,rx,ry,rz", rate=10.0, seed=3)
    settings = simulation.setup.experiment.effective_settings
    assert settings.window == 0.2
    v = simulation.validation
    assert v.rms_nominal_mm > 5.0
    assert v.rms_calibrated_mm < 1e-3 * v.rms_nominal_mm


def test_the_paper_case_at_10_hz_identifies():
    result = paper_experiment(rate=10.0).run()
    assert np.abs(result.phi_error[0]).max() > 0.01
    assert np.abs(result.phi_error[-1]).max() < 1e-5


def test_simulate_takes_a_window_and_says_when_it_is_lengthened(tmp_path):
    nominal = load_robot("ur5")
    setup = prepare_simulation(nominal, axes="x,y,z,rx,ry,rz", window=0.05, duration=0.5)
    assert setup.experiment.effective_settings.window == 0.05
    result = CliRunner().invoke(
        main,
        ["simulate", "--robot", "ur5", "--axes", "x,y,z,rx,ry,rz", "--rate", "10", "--window",
         "0.01", "--duration", "1", "--no-plots", "--out", str(tmp_path / "o")],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "window 0.2 s: at least two control periods at 10 Hz" in result.output


def test_a_1_hz_log_feeds_the_streaming_estimate():
    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    rng = np.random.default_rng(5)
    phi_true = parameters.nominal + rng.normal(0.0, 2e-3, size=len(parameters))
    true_robot = parameters.apply(nominal, phi_true)
    task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)
    times = jittered_times(400.0, 1.0, seed=6)
    q = excitation(times, np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0]), 1.0, (0.01, 0.03, 0.07), 7)
    clean = SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
    ident = identify_from_log(nominal, parameters, task, simulate_log(true_robot, task, times, q,
                                                                      clean, seed=8))  # fmt: skip
    assert ident.estimator.settings.window >= 2.0 * 0.8  # two (jittered) periods
    assert ident.estimator.candidate_count > 100
    gap = np.abs(ident.streaming_completed - ident.calibrated).max()
    assert np.abs(ident.calibrated - parameters.nominal).max() > 1e-3
    assert gap < 1e-6, gap


def test_a_record_rate_thins_the_record_not_the_run():
    full = paper_experiment(duration=1.0).run()
    experiment = paper_experiment(duration=1.0)
    experiment.record_rate = 100.0
    thin = experiment.run()
    assert len(full.t) == 1001 and len(thin.t) == 101
    np.testing.assert_allclose(thin.t, np.arange(101) * 0.01, atol=1e-12)
    assert np.array_equal(thin.phi_hat, full.phi_hat[::10])  # the same run, bit for bit
    assert np.array_equal(thin.q, full.q[::10]) and thin.t[-1] == full.t[-1]
    long = paper_experiment(duration=600.0)
    assert long.record_stride == 6 and long.duration * long.rate / long.record_stride < 100_001
