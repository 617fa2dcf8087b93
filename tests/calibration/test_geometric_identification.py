"""Full-model calibration from logs: static postures through the CLI, priors by
cross-validation, the model comparison, continuous joints."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.calibration_check import check_calibration
from adaptkin.calibration.frames_file import Frames, read_frames
from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry, log_arrays
from adaptkin.exceptions import InvalidArgument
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
        "--prior-log", str(held_path),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["prior_choice"] == "chosen on the prior log"
    assert set(report["prior_log_rms_m_by_prior_scale"]) == {"None", "10.0", "3.0", "1.0", "0.3"}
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
    # beside a URDF rooted at the tracker, frames.json's base is the identity, so that the two
    # files together (adaptkin check, identify --frames) do not apply the base twice
    frames = read_frames(tmp_path / "out" / "frames.json")
    assert np.all(frames.base_xyz == 0.0) and np.all(frames.base_rpy == 0.0)
    assert check_calibration(exported, frames, held).rms_m < 3e-4


def test_a_prior_log_chooses_the_prior_scale_by_its_own_rms_and_beats_cross_validation():
    """Few noisy postures (where priors matter); the prior scale chosen on another, noise-free
    session is the argmin of that session's RMS over the scales tried, and a third session
    shows it no worse than the cross-validated choice."""
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    theta = np.random.default_rng(7).normal(0.0, 2e-3, geometry.size)
    # seed 11: a case where the two choices differ (asserted below); with seed 8 they did
    # until the base and marker pivoted first, and then agreed
    train = posture_log(robot, geometry, theta, 20, 11, noise=5e-4)
    other = posture_log(robot, geometry, theta, 80, 9)
    third = posture_log(robot, geometry, theta, 80, 10)
    scales = (None, 10.0)  # cross-validation chooses None here, the other session 10
    by_cv = identify_geometry(robot, "tool0", train, prior_scales=scales, compare=False)
    by_log = identify_geometry(robot, "tool0", train, prior_scales=scales, compare=False,
                               prior_log=other)  # fmt: skip
    assert by_cv.prior_choice == "cross-validation" and by_cv.cv_by_scale
    assert by_cv.prior_scale != by_log.prior_scale  # the case is one where the choice matters
    assert by_log.prior_choice == "chosen on the prior log" and not by_log.cv_by_scale
    rms = by_log.prior_log_rms_by_scale
    assert set(rms) == {str(s) for s in scales}
    assert by_log.prior_scale == min(scales, key=lambda s: rms[str(s)])
    q, x, _ = log_arrays(robot, other)
    x_fit, _, _ = predict(geometry, by_log.fit.theta, q)
    assert np.sqrt(np.mean(np.sum((x_fit - x) ** 2, axis=1))) == min(rms.values())
    q, x, _ = log_arrays(robot, third)

    def error(ident):
        x_fit, _, _ = predict(geometry, ident.fit.theta, q)
        return np.sqrt(np.mean(np.sum((x_fit - x) ** 2, axis=1)))

    assert error(by_log) <= error(by_cv) + 1e-12
    assert by_log.summary()["prior_choice"] == "chosen on the prior log"


def test_prior_options_are_checked_before_anything_runs(tmp_path):
    entry = get_robot("ur5")
    common = ["identify", "--urdf", str(entry.urdf_path), "--log", str(tmp_path / "none.csv"),
              "--frame", "tool0", "--out", str(tmp_path / "out")]  # fmt: skip
    for extra, words in (
        (["--model", "full", "--prior-scale", "abc"], "--prior-scale"),
        (["--model", "full", "--prior-scale", "-1"], "number > 0 or 'none'"),
        (["--prior-log", str(tmp_path / "x.csv")], "need --model offsets or full"),
    ):
        result = CliRunner().invoke(main, common + extra)
        assert result.exit_code != 0 and words in result.output, result.output
        assert not (tmp_path / "out").exists()


def test_a_motion_is_cross_validated_by_contiguous_stretches_and_postures_interleaved():
    from adaptkin.calibration.geometric_cross_validation import fold_kind
    from adaptkin.calibration.geometric_cross_validation import folds_of as _folds

    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    postures = posture_log(robot, geometry, np.zeros(geometry.size), 40, 11)
    assert fold_kind(log_arrays(robot, postures)[0]) == "interleaved"
    t = np.linspace(0.0, 20.0, 2001)  # 100 Hz, a smooth motion of every joint
    angles = 0.8 * np.sin(np.outer(t, 0.1 * np.arange(1, 7)) + np.arange(6))
    motion = MeasurementLog(t, tuple(robot.one_dof_joint_names), angles, ("x", "y", "z"),
                            np.zeros((len(t), 3)))  # fmt: skip
    q = log_arrays(robot, motion)[0]
    assert fold_kind(q) == "blocked"
    assert fold_kind(q[::50]) == "interleaved"  # decimated to 2 Hz it is a set of postures
    blocks = _folds(len(q), 5, "blocked")
    assert all(np.all(np.diff(b) == 1) for b in blocks)
    assert np.array_equal(np.sort(np.concatenate(blocks)), np.arange(len(q)))


def test_the_full_model_warns_of_a_joint_missing_from_the_log_and_refuses_an_exact_fit():
    import pytest

    from adaptkin.exceptions import NotIdentifiable

    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    theta = np.random.default_rng(12).normal(0.0, 1e-3, geometry.size)
    good = posture_log(robot, geometry, theta, 60, 13, noise=1e-4)
    ident = identify_geometry(robot, "tool0", good, prior_scales=(None,), compare=False)
    assert ident.warnings == [] and ident.summary()["warnings"] == []
    # the elbow moved, but its column is missing from the log (held at 0 in the fit)
    names = list(good.joints)
    kept = [k for k, n in enumerate(names) if n != "elbow_joint"]
    missing = MeasurementLog(good.t, tuple(names[k] for k in kept), good.q[:, kept], good.axes,
                             good.x)  # fmt: skip
    ident = identify_geometry(robot, "tool0", missing, prior_scales=(None,), compare=False)
    assert any("far above the measurement noise" in w for w in ident.warnings), ident.warnings
    few = posture_log(robot, geometry, theta, 14, 14, noise=1e-4)  # 42 values, 30 combinations
    ident = identify_geometry(robot, "tool0", few, prior_scales=(None,), compare=False, folds=2)
    assert any("fewer than 3 each" in w for w in ident.warnings), ident.warnings
    with pytest.raises(NotIdentifiable, match="cannot check a fit"):
        identify_geometry(robot, "tool0", posture_log(robot, geometry, theta, 8, 15),
                          prior_scales=(None,), compare=False, folds=2)  # fmt: skip


def test_a_moved_tracker_is_re_registered_from_frames_json_with_the_geometry_kept(tmp_path):
    # calibrate with the tracker at one pose; move it; on a new session, re-register only the
    # base from calibrated.urdf and frames.json: the marker and the joints' geometry are kept
    # from the calibration, and the new session is predicted to its noise
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    theta = np.random.default_rng(7).normal(0.0, 3e-3, geometry.size)
    marker = geometry.names.index("marker.x")
    theta[marker : marker + 3] = [0.03, -0.02, 0.05]
    first = posture_log(robot, geometry, theta, 60, 8, 1e-5)
    first_path = tmp_path / "first.csv"
    first.write(first_path)
    run = CliRunner().invoke
    result = run(main, [
        "identify", "--urdf", str(entry.urdf_path), "--log", str(first_path), "--frame", "tool0",
        "--joints", ",".join(entry.joints), "--model", "full", "--base", "--marker",
        "--prior-scale", "none", "--out", str(tmp_path / "calibration"),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    moved = theta.copy()  # the tracker moved: 0.4 m and 0.3 rad
    base = [geometry.names.index(f"base.{a}") for a in ("x", "y", "z", "rx", "ry", "rz")]
    moved[base] += [0.4, -0.2, 0.1, 0.1, -0.2, 0.3]
    second = posture_log(robot, geometry, moved, 30, 9, 1e-5)
    second_path = tmp_path / "second.csv"
    second.write(second_path)
    calibration = tmp_path / "calibration"
    result = run(main, [
        "identify", "--urdf", str(calibration / "calibrated.urdf"), "--log", str(second_path),
        "--frame", "tool0", "--joints", ",".join(entry.joints), "--base", "--params", "base.*",
        "--frames", str(calibration / "frames.json"), "--out", str(tmp_path / "again"),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "again" / "report.json").read_text())
    # the noise (1e-5 m per axis, 1.7e-5 m in norm): the kept geometry predicts the new session
    assert report["residual_rms_m"] < 2.5e-5 and report["prior_choice"] == "fixed"
    before = read_frames(calibration / "frames.json")
    after = read_frames(tmp_path / "again" / "frames.json")
    np.testing.assert_array_equal(after.marker_xyz, before.marker_xyz)  # kept

    # the calibration's base equals the true one up to what it shares with the first joint
    # (a transform G on the right, the same in both files): the tracker's motion is recovered
    def pose(frames):
        return pin.SE3(pin.rpy.rpyToMatrix(np.array(frames.base_rpy)), frames.base_xyz)

    motion = pose(after) * pose(before).inverse()
    truth = geometry.base_pose(moved) * geometry.base_pose(theta).inverse()
    np.testing.assert_allclose(motion.translation, truth.translation, atol=1e-5)
    np.testing.assert_allclose(motion.rotation, truth.rotation, atol=1e-5)
    # the same without --frames: the marker is taken at the tool frame's origin, and the fit
    # cannot reach the new session
    result = run(main, [
        "identify", "--urdf", str(calibration / "calibrated.urdf"), "--log", str(second_path),
        "--frame", "tool0", "--joints", ",".join(entry.joints), "--base", "--params", "base.*",
        "--out", str(tmp_path / "plain"),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "plain" / "report.json").read_text())["residual_rms_m"] > 1e-3


def test_frames_of_another_task_frame_are_refused(tmp_path):
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", ["base.*"])
    log = posture_log(robot, geometry, np.zeros(geometry.size), 20, 1)
    frames = Frames(np.zeros(3), np.zeros(3), "wrist_3_link", np.zeros(3))
    with pytest.raises(InvalidArgument, match="'wrist_3_link'.*'tool0'"):
        identify_geometry(robot, "tool0", log, params=["base.*"], frames=frames)


def test_a_pose_log_of_a_body_turned_from_the_frame_needs_the_frames_rotation():
    # a tracked body whose axes are 90 degrees from tool0's: the full model turns the frame
    # (its last origins' rotations) and fits to the noise; the offsets model has no parameter
    # that can, and its residual warning says so
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    rng = np.random.default_rng(0)
    theta = rng.normal(0.0, 2e-3, geometry.size)
    for k, p in enumerate(geometry.parameters):
        if p.kind == "base":
            theta[k] = (1.5, -0.4, 0.3, 0.1, -0.05, 1.2)[p.axis]
        elif p.kind == "marker":
            theta[k] = (0.08, 0.0, 0.05)[p.axis]
    turn = pin.exp3(np.array([0.3, 0.8, -0.5]) / np.linalg.norm([0.3, 0.8, -0.5]) * np.pi / 2)
    angles = rng.uniform(-2.5, 2.5, (80, 6))
    x, R, _ = predict(geometry, theta, robot.configurations(entry.joints, angles))
    x = x + rng.normal(0.0, 1e-4, x.shape)
    rotations = [pin.log3(Rk @ turn @ pin.exp3(rng.normal(0.0, 1e-3, 3))) for Rk in R]
    log = MeasurementLog(np.arange(80.0), tuple(entry.joints), angles,
                         ("x", "y", "z", "rx", "ry", "rz"), np.hstack([x, rotations]))  # fmt: skip
    full = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False)
    assert full.fit.rms < 2e-4
    # its one warning: calibrated.urdf's tool0 becomes the tracked body's frame (the turn)
    assert len(full.warnings) == 1, full.warnings
    assert "axes are turned from those of frame 'tool0'" in full.warnings[0]
    assert "'wrist_3_link-tool0_fixed_joint' by 1.57 rad" in full.warnings[0]
    offsets = identify_geometry(robot, "tool0", log, "offsets", prior_scales=(None,),
                                compare=False)  # fmt: skip
    assert offsets.fit.rms > 5e-3
    assert any("axes are turned from the frame's" in w for w in offsets.warnings)


def test_a_tracked_body_frame_carries_its_mounting_and_the_tool_frame_keeps_its_origin(tmp_path):
    """A camera frame added below tool0 (identity origin), the camera turned 0.9 rad from it:
    the fit on the camera frame turns only the camera's joint, tool0's fixed joint keeps its
    URDF origin exactly in calibrated.urdf, and the written files predict the poses."""
    from adaptkin.calibration.calibration_check import check_calibration
    from adaptkin.calibration.frames_file import read_frames

    entry = get_robot("ur5")
    text = Path(entry.urdf_path).read_text().replace("</robot>", (
        '<link name="camera"/><joint name="tool0-camera" type="fixed"><parent link="tool0"/>'
        '<child link="camera"/><origin xyz="0 0 0" rpy="0 0 0"/></joint></robot>'))  # fmt: skip
    urdf = tmp_path / "ur5_camera.urdf"
    urdf.write_text(text)
    robot = Robot.from_urdf(urdf)
    names = preset_names(robot, "camera", "full", True, True)
    geometry = GeometricModel(robot, "camera", names)
    rng = np.random.default_rng(4)
    theta = np.zeros(geometry.size)
    for k, p in enumerate(geometry.parameters):
        if p.kind == "base":
            theta[k] = (1.2, -0.3, 0.2, 0.05, 0.1, -0.8)[p.axis]
        elif p.kind == "marker":
            theta[k] = (0.03, -0.02, 0.06)[p.axis]
        elif p.owner == "tool0-camera" and p.kind == "rotation":
            theta[k] = (0.9, -0.2, 0.3)[p.axis - 3]
        elif p.owner.startswith(("shoulder", "elbow", "wrist")) and p.kind != "compliance":
            theta[k] = rng.normal(0.0, 2e-3)
    angles = rng.uniform(-2.5, 2.5, (60, 6))
    q = robot.configurations(entry.joints, angles)
    x, R, _ = predict(geometry, theta, q)
    rotations = [pin.log3(Rk) for Rk in R]
    log = MeasurementLog(np.arange(60.0), tuple(entry.joints), angles,
                         ("x", "y", "z", "rx", "ry", "rz"), np.hstack([x, rotations]))  # fmt: skip
    ident = identify_geometry(robot, "camera", log, prior_scales=(None,), compare=False)
    assert ident.fit.rms < 1e-9
    turned = {geometry.parameters[k].owner for k in range(geometry.size)
              if geometry.parameters[k].kind == "rotation"
              and geometry.parameters[k].owner in ("wrist_3_link-tool0_fixed_joint",
                                                    "tool0-camera")
              and abs(ident.fit.theta[k]) > 0}  # fmt: skip
    assert turned == {"tool0-camera"}
    assert any("'tool0-camera' by" in w for w in ident.warnings)
    ident.write(tmp_path / "out")
    calibrated = Robot.from_urdf(tmp_path / "out" / "calibrated.urdf")
    fid_nominal, fid_calibrated = robot.frame_id("tool0"), calibrated.frame_id("tool0")
    kept = calibrated.model.frames[fid_calibrated].placement
    assert kept.isApprox(robot.model.frames[fid_nominal].placement, 1e-12)
    check = check_calibration(calibrated, read_frames(tmp_path / "out" / "frames.json"), log)
    assert check.rms_m < 1e-9 and check.orientation_rms_rad is not None
    assert check.orientation_rms_rad < 1e-9


def test_a_fit_stopped_at_the_step_limit_says_so_and_names_its_least_determined_parameters():
    from adaptkin.calibration.geometric_fit import FitSettings

    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    theta = np.random.default_rng(3).normal(0.0, 3e-3, geometry.size)
    log = posture_log(robot, geometry, theta, 40, 4, 1e-4)
    done = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False)
    assert done.fit.converged and not any("Gauss-Newton steps" in w for w in done.warnings)
    stopped = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False,
                                settings=FitSettings(max_iterations=1))  # fmt: skip
    assert not stopped.fit.converged and stopped.fit.iterations >= 1
    (warning,) = [w for w in stopped.warnings if "Gauss-Newton steps" in w]
    assert "stopped at 1 Gauss-Newton steps" in warning
    named = warning.split("least determined: ")[1].split(")")[0].split(", ")
    assert len(named) == 3 and all(n.split(" = ")[0] in geometry.names for n in named)
    # the stopped fit is still returned, whole: its estimate, report and files
    summary = stopped.summary()
    assert np.all(np.isfinite(summary["theta"])) and summary["converged"] is False
    assert warning in summary["warnings"] and summary["iterations"] == stopped.fit.iterations
