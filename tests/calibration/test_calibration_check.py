"""``adaptkin check``: a calibration written as URDF + frames.json, scored on logs made from the
same geometry by the full model's own prediction (GeometricModel), nothing fitted."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.calibration_check import check_calibration
from adaptkin.calibration.frames_file import read_frames, write_frames
from adaptkin.calibration.geometric_fit import predict
from adaptkin.exceptions import FrameNotFound
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

NOISE = 1e-4  # [m] per axis


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A UR5 geometry (origins, offsets, base far away, marker off the flange) written as the
    calibration files identify writes, and the model that made them."""
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    theta = np.random.default_rng(0).normal(0.0, 3e-3, geometry.size)
    for k, p in enumerate(geometry.parameters):
        if p.kind == "base":
            theta[k] = (1.2, -0.3, 0.4, 0.1, -0.2, 0.9)[p.axis]
        elif p.kind == "marker":
            theta[k] = (0.05, -0.02, 0.07)[p.axis]
    folder = tmp_path_factory.mktemp("calibration")
    (folder / "calibrated.urdf").write_text(geometry.urdf_text(theta))
    base = geometry.base_pose(theta)
    write_frames(folder / "frames.json", base.translation, pin.rpy.matrixToRpy(base.rotation),
                 "tool0", geometry.marker_position(theta))  # fmt: skip
    return entry, geometry, theta, folder


def pose_log(entry, geometry, theta, count, seed, span=2.5, orientation=False):
    """Postures within ``[-span, span]`` measured by the model at ``theta`` with noise."""
    rng = np.random.default_rng(seed)
    joints = tuple(entry.joints)
    q = rng.uniform(-span, span, (count, len(joints)))
    x, R, _ = predict(geometry, theta, geometry.robot.configurations(joints, q))
    x = x + rng.normal(0.0, NOISE, x.shape)
    axes, values = ("x", "y", "z"), x
    if orientation:
        rotations = [Rk @ pin.exp3(rng.normal(0.0, 1e-3, 3)) for Rk in R]
        axes += ("rx", "ry", "rz")
        values = np.hstack([x, [pin.log3(Rk) for Rk in rotations]])
    return MeasurementLog(np.arange(count, dtype=float), joints, q, axes, values)


def test_a_calibration_scored_on_its_own_geometry_is_at_the_noise(calibrated):
    entry, geometry, theta, folder = calibrated
    robot = Robot.from_urdf(folder / "calibrated.urdf")
    frames = read_frames(folder / "frames.json")
    result = check_calibration(robot, frames, pose_log(entry, geometry, theta, 400, 1,
                                                       orientation=True))  # fmt: skip
    assert result.samples == 400
    assert result.rms_m == pytest.approx(NOISE * np.sqrt(3), rel=0.15)
    np.testing.assert_allclose(result.axis_rms_m, NOISE, rtol=0.2)
    assert result.orientation_rms_rad == pytest.approx(1e-3 * np.sqrt(3), rel=0.15)
    assert result.worst[0][1] == result.max_m and len(result.worst) == 5
    # the nominal arm (the URDF before calibration) with the same frames is far off
    nominal = check_calibration(geometry.robot, frames, pose_log(entry, geometry, theta, 50, 2))
    assert nominal.rms_m > 20 * result.rms_m


def test_joints_beyond_the_reference_range_are_named(calibrated):
    entry, geometry, theta, folder = calibrated
    robot = Robot.from_urdf(folder / "calibrated.urdf")
    frames = read_frames(folder / "frames.json")
    narrow = pose_log(entry, geometry, theta, 60, 3, span=0.5)
    wide = pose_log(entry, geometry, theta, 60, 4, span=2.5)
    result = check_calibration(robot, frames, wide, reference=narrow)
    assert len(result.range_warnings) == len(entry.joints)
    assert all("learned over" in line for line in result.range_warnings)
    assert check_calibration(robot, frames, narrow, reference=wide).range_warnings == []


def test_the_command_prints_writes_json_and_refuses_an_unknown_frame(calibrated, tmp_path):
    entry, geometry, theta, folder = calibrated
    log_path = pose_log(entry, geometry, theta, 100, 5).write(tmp_path / "today.csv")
    out = tmp_path / "check.json"
    args = ["check", "--urdf", str(folder / "calibrated.urdf"), "--frames",
            str(folder / "frames.json"), "--log", str(log_path), "--json", str(out)]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "position error: RMS 0.1" in result.output and "largest: t " in result.output
    summary = json.loads(out.read_text())
    assert summary["samples"] == 100 and summary["orientation_rms_rad"] is None
    frames = read_frames(folder / "frames.json")
    wrong = write_frames(tmp_path / "wrong.json", frames.base_xyz, frames.base_rpy, "no_such_link",
                         frames.marker_xyz)  # fmt: skip
    args[4] = str(wrong)
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2 and "no_such_link" in result.output
    with pytest.raises(FrameNotFound):
        check_calibration(Robot.from_urdf(folder / "calibrated.urdf"), read_frames(wrong),
                          pose_log(entry, geometry, theta, 5, 6))  # fmt: skip


def test_a_log_in_the_root_frame_is_checked_with_frame_alone(tmp_path):
    """A translation-model calibration (no frames.json): --frame F, the log measuring F's origin
    in the URDF root's frame; the same figures as an identity frames.json gives."""
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "translations"))
    theta = np.random.default_rng(3).normal(0.0, 2e-3, geometry.size)
    (tmp_path / "calibrated.urdf").write_text(geometry.urdf_text(theta))
    log = pose_log(entry, geometry, theta, 60, 7).write(tmp_path / "held_out.csv")
    common = ["check", "--urdf", str(tmp_path / "calibrated.urdf"), "--log", str(log)]
    result = CliRunner().invoke(main, [*common, "--frame", "tool0", "--json",
                                       str(tmp_path / "a.json")])  # fmt: skip
    assert result.exit_code == 0, result.output
    identity = write_frames(tmp_path / "frames.json", np.zeros(3), np.zeros(3), "tool0",
                            np.zeros(3))  # fmt: skip
    same = CliRunner().invoke(main, [*common, "--frames", str(identity), "--json",
                                     str(tmp_path / "b.json")])  # fmt: skip
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert a == b and a["rms_m"] == pytest.approx(NOISE * np.sqrt(3), rel=0.25)
    nominal = CliRunner().invoke(main, ["check", "--urdf", str(entry.urdf_path), "--log",
                                        str(log), "--frame", "tool0"])  # fmt: skip
    assert nominal.exit_code == 0 and "position error: RMS" in nominal.output
    for wrong in ([], ["--frame", "tool0", "--frames", str(identity)]):
        refused = CliRunner().invoke(main, [*common, *wrong])
        assert refused.exit_code == 2 and "--frame" in refused.output
    unknown = CliRunner().invoke(main, [*common, "--frame", "no_such_link"])
    assert unknown.exit_code == 2 and "no_such_link" in unknown.output
    assert same.exit_code == 0
