"""Full-model calibration from logs: static postures through the CLI, priors by
cross-validation, the model comparison, continuous joints."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.frames_file import read_frames
from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot


def posture_log(robot, geometry, theta, count, seed, noise=0.0):
    """A static-posture log (one row per pose, t = index) of the model at ``theta``."""
    rng = np.random.default_rng(seed)
    names = [n for n in robot.one_dof_joint_names]
    angles = rng.uniform(-2.5, 2.5, (count, len(names)))
    log = MeasurementLog(np.arange(count, dtype=float), tuple(names), angles, ("x", "y", "z"),
                         np.zeros((count, 3)))  # fmt: skip
    q, _, _ = log_arrays(robot, log)
    x, _, _ = predict(geometry, theta, q)
    log.x[:] = x + rng.normal(0.0, noise, x.shape)
    return log


def test_the_full_model_from_kinova_postures_with_continuous_joints_reaches_the_truth(tmp_path):
    entry = get_robot("kinova")  # joints 1, 4, 6 are continuous
    robot = Robot.from_urdf(entry.urdf_path)
    frame = entry.default_frame
    geometry = GeometricModel(robot, frame, preset_names(robot, frame, "full", True, True))
    rng = np.random.default_rng(0)
    theta = rng.normal(0.0, 3e-3, geometry.size)
    train = posture_log(robot, geometry, theta, 80, 1)
    ident = identify_geometry(robot, frame, train, prior_scales=(None,), compare=False)
    test = posture_log(robot, geometry, theta, 100, 2)
    q, x, _ = log_arrays(robot, test)
    x_fit, _, _ = predict(geometry, ident.fit.theta, q)
    assert np.max(np.abs(x_fit - x)) < 1e-9  # continuous joints read as angles, not cosines
    written = ident.write(tmp_path)
    assert set(written) == {"calibrated.urdf", "frames.json", "report.json"}
    frames = read_frames(tmp_path / "frames.json")
    base = geometry.base_pose(ident.fit.theta)
    np.testing.assert_allclose(frames.base_xyz, base.translation, atol=1e-12)
    np.testing.assert_allclose(pin.rpy.rpyToMatrix(np.array(frames.base_rpy)), base.rotation,
                               atol=1e-12)  # fmt: skip


def test_identify_model_full_writes_a_report_with_the_comparison_and_held_out_error(tmp_path):
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    theta = np.random.default_rng(3).normal(0.0, 3e-3, geometry.size)
    train, held = (
        posture_log(robot, geometry, theta, 60, 4, 1e-4),
        posture_log(robot, geometry, theta, 40, 5, 1e-4),
    )
    train_path, held_path = tmp_path / "train.csv", tmp_path / "held.csv"
    train.write(train_path)
    held.write(held_path)
    result = CliRunner().invoke(main, [
        "identify", "--urdf", str(entry.urdf_path), "--log", str(train_path), "--frame",
        "tool0", "--joints", ",".join(entry.joints), "--model", "full", "--base", "--marker",
        "--validate", str(held_path), "--world-link", "tracker", "--out", str(tmp_path / "out"),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert set(report["cross_validated_rms_m_by_model"]) == {"translations", "offsets", "full"}
    assert report["held_out_rms_m"] < 3e-4  # 0.1 mm noise per axis on the held-out postures
    # 4 R + 3 at the solution: the fitted marker is off the last joint's axis
    assert len(report["identified"]) == 27
    assert set(report["hints"]) == set(report["not_identified"])
    assert "cross-validated RMS by model" in result.output
    # the calibrated URDF rooted at the tracker predicts the measurements, with the marker
    exported = Robot.from_urdf(tmp_path / "out" / "calibrated.urdf")
    marker = read_frames(tmp_path / "out" / "frames.json").marker_xyz
    q, x, _ = log_arrays(robot, held)
    x_file = np.array([exported.frame_pose(qk, "tool0").act(np.array(marker)) for qk in q])
    assert np.sqrt(np.mean(np.sum((x_file - x) ** 2, axis=1))) < 3e-4
