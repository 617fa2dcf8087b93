"""Identification from logs: seeded UR5 accuracy, agreement of streaming and batch,
non-identifiable parameters, the identify command (and its report)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.calibration.log_identification import (
    IdentifySettings,
    identify_from_log,
    validate_on_log,
)
from adaptkin.exceptions import NotIdentifiable
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

Q0 = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])


@pytest.fixture(scope="module")
def ur5():
    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    parameters = ParameterSet(nominal, chain_parameter_names(nominal, "tool0"))
    rng = np.random.default_rng(7)
    phi_true = parameters.nominal + rng.normal(0.0, 1e-3, size=len(parameters))
    true_robot = parameters.apply(nominal, phi_true)
    task = Task.create(nominal, "tool0", "x,y,z", entry.joints, square=False)

    def log(duration, seed, sensor, rate=100.0, amplitude=1.0):
        times = jittered_times(duration, rate, seed=seed)
        q = excitation(times, Q0, amplitude, seed=seed + 1)
        return simulate_log(true_robot, task, times, q, sensor, seed=seed + 2)

    return entry, nominal, parameters, task, phi_true, log


def test_noisy_log_calibrates_like_the_noise_free_one(ur5):
    _, nominal, parameters, task, _, log = ur5
    clean_sensor = SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
    noisy = identify_from_log(nominal, parameters, task, log(30, 1, SensorModel()))
    clean = identify_from_log(nominal, parameters, task, log(30, 1, clean_sensor))
    held_out = log(10, 50, SensorModel(outliers=0))
    models = {"nominal": parameters.nominal, "noisy": noisy.calibrated, "clean": clean.calibrated}
    models["streaming"] = noisy.streaming_completed
    v = validate_on_log(nominal, parameters, task, models, held_out)
    assert v["nominal"]["rms"] > 1e-3
    assert v["noisy"]["rms"] < 2e-4
    assert v["noisy"]["rms"] <= 1.5 * v["clean"]["rms"]
    assert v["streaming"]["rms"] < 2.5e-4
    # the streaming estimate agrees with the batch one on the same windows
    assert noisy.agreement.size > 0 and noisy.agreement.max() < 3.0


def test_determined_parameters_are_within_their_reported_uncertainty(ur5):
    _, nominal, parameters, task, phi_true, log = ur5
    ident = identify_from_log(nominal, parameters, task, log(30, 3, SensorModel()))
    fit = ident.absolute_fit
    alone = fit.support > 1 - 1e-6
    assert alone.sum() >= 8
    z = np.abs(fit.phi - phi_true)[alone] / fit.std[alone]
    assert z.max() < 4.0
    # the rest is determined only in combination: the prediction is right even so
    assert np.all(fit.std[alone] < 5e-4)


def test_unexcited_parameters_are_named_with_the_joints_to_move(ur5):
    _, nominal, parameters, task, phi_true, _ = ur5
    times = jittered_times(10, 100.0, seed=5)
    q = excitation(times, Q0, 1.0, seed=6)
    q[:, 3:] = Q0[3:]  # the wrist never moves
    true_robot = parameters.apply(nominal, phi_true)
    frozen = simulate_log(true_robot, task, times, q, SensorModel(outliers=0), seed=9)
    with pytest.raises(NotIdentifiable) as info:
        identify_from_log(nominal, parameters, task, frozen, strict=True)
    error = info.value
    assert "wrist_3_joint.x" in error.parameters
    assert "move wrist_1_joint, wrist_2_joint" in error.hint
    ident = identify_from_log(nominal, parameters, task, frozen)
    k = parameters.index("wrist_3_link-tool0_fixed_joint.z")
    assert "move" in ident.hints["wrist_3_link-tool0_fixed_joint.z"]
    assert ident.absolute_fit.support[k] < 1 - 1e-6


def test_a_log_without_motion_is_not_identifiable(ur5):
    _, nominal, parameters, task, _, log = ur5
    still = log(3, 6, SensorModel(outliers=0), amplitude=0.0)
    with pytest.raises(NotIdentifiable, match="no window"):
        identify_from_log(nominal, parameters, task, still, IdentifySettings())


def test_identify_command_writes_the_calibrated_urdf(ur5, tmp_path):
    entry, nominal, parameters, task, _, log = ur5
    log(20, 11, SensorModel()).write(tmp_path / "train.csv")
    log(5, 12, SensorModel(outliers=0)).write(tmp_path / "val.csv")
    result = CliRunner().invoke(
        main,
        [
            "identify",
            "--urdf",
            str(entry.urdf_path),
            "--log",
            str(tmp_path / "train.csv"),
            "--frame",
            "tool0",
            "--joints",
            ",".join(entry.joints),
            "--validate",
            str(tmp_path / "val.csv"),
            "--out",
            str(tmp_path / "out"),
        ],
    )
    assert result.exit_code == 0, result.output
    out = tmp_path / "out"
    summary = json.loads((out / "results.json").read_text())
    calibrated = Robot.from_urdf(out / "calibrated.urdf")
    read_back = ParameterSet(calibrated, parameters.names).read(calibrated.model)
    np.testing.assert_allclose(read_back, summary["batch_absolute"]["phi"], atol=1e-12)
    v = summary["validation"]
    assert v["calibrated"]["rms"] < v["nominal"]["rms"] / 5
    estimates = np.load(out / "estimates.npz")
    assert estimates["phi_hat"].shape == (len(estimates["t"]), len(parameters))
    assert "Held-out validation" in (out / "report.md").read_text()
    predicted = json.loads((out / "prediction.json").read_text())
    assert predicted["measured_held_out_residual_rms_m"] == v["calibrated"]["rms"]
    assert predicted["predicted_held_out_residual_rms_m"] == pytest.approx(
        v["calibrated"]["rms"], rel=0.2
    )
    assert "held-out residual RMS: measured" in result.output


def test_identify_command_reports_a_bad_log(ur5, tmp_path):
    entry = ur5[0]
    (tmp_path / "bad.csv").write_text("t,shoulder_pan_joint,x,y,z\n0,0,0,0,0\n0,0,0,0,0\n")
    result = CliRunner().invoke(
        main,
        ["identify", "--urdf", str(entry.urdf_path), "--log", str(tmp_path / "bad.csv")]
        + ["--frame", "tool0", "--joints", "shoulder_pan_joint", "--out", str(tmp_path / "o")],
    )
    assert result.exit_code != 0
    assert "LogFormatError" in result.output and "line 3: time does not increase" in result.output


def test_offsets_seen_only_in_absolute_positions_are_identified(ur5):
    """The base translation vanishes from every window (12) but not from absolute positions."""
    _, nominal, _, task, _, log = ur5
    base = ParameterSet(nominal, ["world_joint.*"])
    true_robot = base.apply(nominal, base.nominal + np.array([0.003, -0.002, 0.004]))
    times = jittered_times(5, 100.0, seed=1)
    q = excitation(times, Q0, 1.0, seed=2)
    exact = SensorModel(noise_std=0.0, outliers=0)
    moving = simulate_log(true_robot, task, times, q, exact, seed=3)
    ident = identify_from_log(nominal, base, task, moving)
    assert ident.windows_fit.rank == 0
    np.testing.assert_allclose(ident.calibrated - base.nominal, [0.003, -0.002, 0.004], atol=1e-9)


def test_the_streaming_estimate_of_a_noisy_log_reaches_the_batch_fit(ur5):
    """Held out on noise-free samples, so that the error is the model's own (the held-out noise
    alone would give ~0.17 mm): the one estimator, fed the log sample by sample, within 1.5x of
    robust batch least squares on every sample, on a log with 0.1 mm noise, dropouts and
    tracker glitches."""
    _, nominal, parameters, task, _, log = ur5
    noisy = identify_from_log(nominal, parameters, task, log(30, 1, SensorModel()))
    held_out = log(10, 50, SensorModel(noise_std=0.0, dropout=0.0, outliers=0))
    models = {"batch": noisy.calibrated, "streaming": noisy.streaming_completed}
    v = validate_on_log(nominal, parameters, task, models, held_out)
    assert v["batch"]["rms"] < 2e-5  # the floor is far below the held-out noise of 0.17 mm
    assert v["streaming"]["rms"] <= 1.5 * v["batch"]["rms"]
    assert noisy.estimator.gate.rejected > 0  # the glitches were screened
