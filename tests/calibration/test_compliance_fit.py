"""Gravity compliances in the batch calibration: recovered exactly from noise-free postures,
what a rigid model leaves of them, the report's note, the written calibration (frames.json
carries them), and where they are refused (the command line without the batch fit); online
estimation is tests/control/test_geometric_compliance_online.py."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.calibration_check import check_calibration
from adaptkin.calibration.frames_file import Frames, read_frames, write_frames
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_identification import (
    GeometricIdentification,
    identify_geometry,
)
from adaptkin.calibration.session_identification import identify_sessions
from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

FRAME = "tool0"
#: True compliances [rad/Nm]: stiffnesses of 2500, 4000 and 10 000 Nm/rad; the wrists' small
#: gravity torques give them little to show, so they stay nominal.
TRUE = {"shoulder_lift_joint": -4e-4, "elbow_joint": -2.5e-4, "wrist_1_joint": -1e-4}


@pytest.fixture(scope="module")
def ur5_postures():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    names = preset_names(robot, FRAME, "full", True, True, compliance=True)
    geometry = GeometricModel(robot, FRAME, names)
    rng = np.random.default_rng(11)
    theta = np.zeros(geometry.size)
    for k, parameter in enumerate(geometry.parameters):
        scale = {"translation": 2e-3, "rotation": 2e-3, "offset": 5e-3, "base": 0.05,
                 "marker": 0.05, "compliance": 0.0}  # fmt: skip
        theta[k] = rng.normal(0.0, scale[parameter.kind])
    for joint, value in TRUE.items():
        theta[geometry.names.index(f"{joint}.compliance")] = value
    q = np.random.default_rng(12).uniform(-np.pi, np.pi, (160, robot.model.nq))
    x, _, _ = predict(geometry, theta, q)
    return robot, geometry, theta, q, x


@dataclasses.dataclass
class Written:
    """The noise-free postures' log, its compliant calibration and what it wrote."""

    log: MeasurementLog
    ident: GeometricIdentification
    frames: Frames
    calibrated: Robot


@pytest.fixture(scope="module")
def written(ur5_postures, tmp_path_factory):
    robot, geometry, theta, q, x = ur5_postures
    joints = tuple(robot.model.names[1:])
    log = MeasurementLog(np.arange(len(q), dtype=float), joints, q, ("x", "y", "z"), x)
    ident = identify_geometry(robot, FRAME, log, "full", compliance=True, prior_scales=(None,),
                              compare=False)  # fmt: skip
    folder = tmp_path_factory.mktemp("written")
    ident.write(folder)
    return Written(log, ident, read_frames(folder / "frames.json"),
                   Robot.from_urdf(folder / "calibrated.urdf"))  # fmt: skip


def write_log(robot: Robot, q: np.ndarray, x: np.ndarray, path: Path) -> Path:
    """The postures as a CSV log (``t``, every joint, ``x, y, z``)."""
    rows = [",".join(["t", *robot.model.names[1:], "x", "y", "z"])]
    rows += [",".join(repr(float(v)) for v in (k, *q[k], *x[k])) for k in range(len(q))]
    path.write_text("\n".join(rows) + "\n")
    return path


def rms(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((x - y) ** 2, axis=1))))


def test_noise_free_postures_give_the_compliances_and_the_geometry_exactly(ur5_postures):
    robot, geometry, theta, q, x = ur5_postures
    train, test = slice(0, 100), slice(100, None)
    fit = fit_geometry(geometry, q[train], x[train], settings=FitSettings(outlier_threshold=None))
    assert fit.converged and fit.rms < 1e-10
    identified = {geometry.names[k] for k in fit.identified}
    for joint, value in TRUE.items():
        name = f"{joint}.compliance"
        assert name in identified
        assert fit.theta[geometry.names.index(name)] == pytest.approx(value, rel=1e-6)
    # the shoulder pan's axis is vertical: no gravity torque, nothing to identify
    assert "shoulder_pan_joint.compliance" not in identified
    x_fit, _, _ = predict(geometry, fit.theta, q[test])
    assert rms(x_fit, x[test]) < 1e-9
    # a rigid model cannot absorb a load-dependent offset: held out it is off by the deflection
    rigid = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True))
    rigid_fit = fit_geometry(
        rigid, q[train], x[train], settings=FitSettings(outlier_threshold=None)
    )
    x_rigid, _, _ = predict(rigid, rigid_fit.theta, q[test])
    assert rms(x_rigid, x[test]) > 1e-4


def test_identify_reports_the_compliances_and_what_the_urdf_leaves_out(ur5_postures, tmp_path):
    robot, geometry, theta, q, x = ur5_postures
    noisy = x + np.random.default_rng(13).normal(0.0, 5e-5, x.shape)
    joints = tuple(robot.model.names[1:])
    log = MeasurementLog(np.arange(len(q), dtype=float), joints, q, ("x", "y", "z"), noisy)
    ident = identify_geometry(robot, FRAME, log, "full", compliance=True, prior_scales=(None,),
                              compare=False)  # fmt: skip
    note = next(w for w in ident.warnings if w.startswith("gravity compliances fitted"))
    assert (
        "shoulder_lift_joint.compliance" in note
        and "(frames.json does, for the gravity torques" in note
    )
    stiffness = re.search(r"shoulder_lift_joint\.compliance = \S+ \+- \S+ mrad/Nm "
                          r"\(k = (\S+) Nm/rad\)", note)  # fmt: skip
    assert stiffness is not None and float(stiffness.group(1)) == pytest.approx(2500, rel=0.05)
    assert "positive" not in note
    ident.write(tmp_path)
    report = json.loads((tmp_path / "report.json").read_text())
    value = report["theta"][report["parameters"].index("shoulder_lift_joint.compliance")]
    assert value == pytest.approx(TRUE["shoulder_lift_joint"], rel=0.05)
    urdf = (tmp_path / "calibrated.urdf").read_text()
    assert "compliance" not in urdf
    assert report["compliance_rad_per_Nm"]["shoulder_lift_joint"] == value


def test_a_positive_compliance_is_named(ur5_postures):
    robot, geometry, theta, q, x = ur5_postures
    flipped = theta.copy()
    flipped[geometry.names.index("elbow_joint.compliance")] = 3e-4
    x_flipped, _, _ = predict(geometry, flipped, q)
    joints = tuple(robot.model.names[1:])
    log = MeasurementLog(np.arange(len(q), dtype=float), joints, q, ("x", "y", "z"), x_flipped)
    ident = identify_geometry(robot, FRAME, log, "full", compliance=True, prior_scales=(None,),
                              compare=False)  # fmt: skip
    note = next(w for w in ident.warnings if w.startswith("gravity compliances fitted"))
    assert note.endswith("positive (turning against the load, not elasticity): "
                         "elbow_joint.compliance")  # fmt: skip


def test_the_command_line_fits_compliances_only_in_the_batch_fit(ur5_postures, tmp_path):
    robot, geometry, theta, q, x = ur5_postures
    path = write_log(robot, q, x, tmp_path / "log.csv")
    urdf = str(get_robot("ur5").urdf_path)
    runner = CliRunner()
    common = ["identify", "--urdf", urdf, "--log", str(path), "--frame", FRAME]
    refused = runner.invoke(main, [*common, "--compliance", "--out", str(tmp_path / "t")])
    assert refused.exit_code != 0 and "--compliance" in refused.output
    done = runner.invoke(main, [*common, "--model", "full", "--base", "--marker", "--compliance",
                                "--prior-scale", "none", "--out", str(tmp_path / "f")])  # fmt: skip
    assert done.exit_code == 0, done.output
    report = json.loads((tmp_path / "f" / "report.json").read_text())
    assert "elbow_joint.compliance" in report["identified"]
    value = report["theta"][report["parameters"].index("elbow_joint.compliance")]
    assert value == pytest.approx(TRUE["elbow_joint"], rel=1e-6)


def test_the_written_calibration_predicts_with_its_compliances(ur5_postures, written):
    """calibrated.urdf + frames.json (with its compliance key), the torques from the nominal
    URDF they refer to, give the identified model's predictions to 1e-9 m on 1000
    configurations; without the compliances they are off by the deflections; with the
    calibrated URDF's own torques, by the compliances times the torques' change with the
    geometry (second order: below the deflections themselves)."""
    robot = ur5_postures[0]
    ident, frames, calibrated = written.ident, written.frames, written.calibrated
    assert frames.compliance["elbow_joint"] == pytest.approx(TRUE["elbow_joint"], rel=1e-6)
    base = pin.SE3(pin.rpy.rpyToMatrix(*frames.base_rpy), frames.base_xyz)
    configurations = np.random.default_rng(14).uniform(-np.pi, np.pi, (1000, robot.model.nq))
    expected, _, _ = predict(ident.geometry, ident.fit.theta, configurations)
    errors = {}
    for label, compliance, torques in (("exact", frames.compliance, robot),
                                       ("rigid", {}, None),
                                       ("own torques", frames.compliance, None)):  # fmt: skip
        reloaded = GeometricModel(calibrated, FRAME, ["base.x"], base=base,
                                  marker=frames.marker_xyz, compliance=compliance,
                                  torques=torques)  # fmt: skip
        x_file, _, _ = predict(reloaded, np.zeros(1), configurations)
        errors[label] = float(np.max(np.linalg.norm(x_file - expected, axis=1)))
    assert errors["exact"] < 1e-9
    assert errors["rigid"] > 1e-4
    assert 1e-9 < errors["own torques"] < 0.5 * errors["rigid"]


def test_frames_json_keeps_the_compliances_and_refuses_bad_ones(tmp_path):
    urdf = get_robot("ur5").urdf_path
    path = write_frames(tmp_path / "frames.json", [0.1, 0, 0], [0, 0, 0.2], FRAME, [0, 0, 0.1],
                        {"elbow_joint": -2.5e-4}, urdf)  # fmt: skip
    frames = read_frames(path)
    assert frames.compliance == {"elbow_joint": -2.5e-4}
    assert frames.torques_urdf == Path(urdf).name
    assert frames.torques_urdf_sha256 == hashlib.sha256(Path(urdf).read_bytes()).hexdigest()
    plain = read_frames(write_frames(tmp_path / "plain.json", [0, 0, 0], [0, 0, 0], FRAME,
                                     [0, 0, 0]))  # fmt: skip
    assert plain.compliance == {} and plain.torques_urdf is None
    with pytest.raises(InvalidArgument, match="compliance"):
        write_frames(tmp_path / "bad.json", [0, 0, 0], [0, 0, 0], FRAME, [0, 0, 0],
                     {"elbow_joint": float("nan")}, urdf)  # fmt: skip
    with pytest.raises(InvalidArgument, match="torques_urdf"):
        write_frames(tmp_path / "bad.json", [0, 0, 0], [0, 0, 0], FRAME, [0, 0, 0],
                     {"elbow_joint": -1e-4})  # fmt: skip
    text = json.loads(path.read_text())
    text["compliance"]["rad_per_Nm"] = {"elbow_joint": "stiff"}
    (tmp_path / "odd.json").write_text(json.dumps(text))
    with pytest.raises(LogFormatError, match="compliance: expected .'rad_per_Nm'"):
        read_frames(tmp_path / "odd.json")
    robot = Robot.from_urdf(urdf)
    with pytest.raises(InvalidArgument, match="not a revolute joint of the chain"):
        GeometricModel(robot, FRAME, ["base.x"], compliance={"tool0": 1e-3})


def test_re_registering_from_the_calibrated_urdf_alone_warns(ur5_postures, written):
    """identify --frames on the calibrated URDF: its own torques are not those the compliances
    refer to, and the warning says so; with the nominal URDF's torques it says nothing."""
    robot = ur5_postures[0]
    log, frames, calibrated = written.log, written.frames, written.calibrated
    alone = identify_geometry(calibrated, FRAME, log, params=["base.*"], compare=False,
                              frames=frames)  # fmt: skip
    assert any(w.startswith("frames.json's compliances refer to the gravity torques of ur5")
               for w in alone.warnings)  # fmt: skip
    exact = identify_geometry(calibrated, FRAME, log, params=["base.*"], compare=False,
                              frames=frames, torques=robot)  # fmt: skip
    assert not any("refer to the gravity torques" in w for w in exact.warnings)
    assert exact.fit.rms < 1e-9 < alone.fit.rms


def test_identify_frames_takes_the_torques_urdf(ur5_postures, tmp_path):
    robot, geometry, theta, q, x = ur5_postures
    path = write_log(robot, q, x, tmp_path / "log.csv")
    urdf = str(get_robot("ur5").urdf_path)
    runner = CliRunner()
    fit = ["identify", "--urdf", urdf, "--log", str(path), "--frame", FRAME, "--model", "full",
           "--base", "--marker", "--compliance", "--prior-scale", "none"]  # fmt: skip
    first = runner.invoke(main, [*fit, "--out", str(tmp_path / "c")])
    assert first.exit_code == 0, first.output
    again = ["identify", "--urdf", str(tmp_path / "c" / "calibrated.urdf"), "--log", str(path),
             "--frame", FRAME, "--base", "--params", "base.*", "--frames",
             str(tmp_path / "c" / "frames.json")]  # fmt: skip
    alone = runner.invoke(main, [*again, "--out", str(tmp_path / "a")])
    assert alone.exit_code == 0 and "refer to the gravity torques of" in alone.output
    exact = runner.invoke(main, [*again, "--torques-urdf", urdf, "--out", str(tmp_path / "e")])
    assert exact.exit_code == 0 and "refer to the gravity torques of" not in exact.output
    frames = read_frames(tmp_path / "e" / "frames.json")
    assert frames.compliance == read_frames(tmp_path / "c" / "frames.json").compliance
    assert frames.torques_urdf == Path(urdf).name  # the re-registration keeps their reference


def test_check_scores_a_compliant_calibration_with_its_compliances(ur5_postures, written):
    robot = ur5_postures[0]
    log, frames, calibrated = written.log, written.frames, written.calibrated
    exact = check_calibration(calibrated, frames, log, torques=robot)
    assert exact.rms_m < 1e-9 and exact.notes == []
    alone = check_calibration(calibrated, frames, log)
    assert 1e-9 < alone.rms_m < 1e-3 and "refer to the gravity torques" in alone.notes[0]
    rigid = check_calibration(calibrated, dataclasses.replace(frames, compliance={}), log)
    assert rigid.rms_m > 1e-3


def test_several_sessions_share_the_compliances(ur5_postures, tmp_path):
    """Two sessions in two tracker frames: one geometry and one set of compliances, exact on
    noise-free postures, written into every session's frames file."""
    robot, geometry, theta, q, x = ur5_postures
    moved = theta.copy()
    for k, parameter in enumerate(geometry.parameters):
        if parameter.kind == "base":
            moved[k] += 0.3 if parameter.axis < 3 else 0.4
    x2, _, _ = predict(geometry, moved, q[80:])
    joints = tuple(robot.model.names[1:])
    logs = [
        MeasurementLog(np.arange(80.0), joints, q[:80], ("x", "y", "z"), x[:80]),
        MeasurementLog(np.arange(80.0), joints, q[80:], ("x", "y", "z"), x2),
    ]
    ident = identify_sessions(robot, FRAME, logs, ["a", "b"], "full", prior_scales=(None,),
                              compare=False, compliance=True)  # fmt: skip
    assert max(ident.rms_by_session) < 1e-9
    names = ident.sessions.names
    value = ident.fit.theta[names.index("elbow_joint.compliance")]
    assert value == pytest.approx(TRUE["elbow_joint"], rel=1e-6)
    ident.write(tmp_path)
    for name in ("a", "b"):
        frames = read_frames(tmp_path / f"frames_{name}.json")
        assert frames.compliance["elbow_joint"] == pytest.approx(value, rel=1e-12)
