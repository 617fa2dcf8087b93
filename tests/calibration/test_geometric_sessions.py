"""One geometry on several sessions, each with its own tracker frame (and marker): the combined
model's Jacobian against finite differences, pooled fits against single-session ones on seeded
UR5 sessions, the command line and its refusals."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.calibration.calibration_check import check_calibration
from adaptkin.calibration.frames_file import read_frames
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_sessions import (
    SessionGeometry,
    fit_sessions,
    session_configurations,
)
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.session_identification import identify_sessions
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import MeasurementLog, read_log
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.robot import Robot

NOISE = 1e-4  # [m] per axis
BASES = [(1.5, -0.4, 0.3, 0.1, -0.05, 1.2), (0.2, 1.4, 0.1, -0.1, 0.05, -2.0),
         (-1.0, -1.0, 0.5, 0.0, 0.2, 0.7)]  # fmt: skip
MARKERS = [(0.08, 0.0, 0.05), (0.05, 0.03, 0.06), (0.08, -0.02, 0.04)]
KEEP_ALL = FitSettings(outlier_threshold=None)


def truths(geometry, markers, seed=0):
    """The true parameters of each session: the same joints, its base (and marker)."""
    joints = np.random.default_rng(seed).normal(0.0, 3e-3, geometry.size)
    out = []
    for base, marker in zip(BASES, markers, strict=True):
        theta = joints.copy()
        for k, p in enumerate(geometry.parameters):
            if p.kind == "base":
                theta[k] = base[p.axis]
            elif p.kind == "marker":
                theta[k] = marker[p.axis]
        out.append(theta)
    return out


def sessions(entry, robot, geometry, thetas, count, seed):
    """Each session in its own region of the joint space (shifted by 0.8 rad), with noise."""
    rng = np.random.default_rng(seed)
    qs, xs = [], []
    for s, theta in enumerate(thetas):
        q = robot.configurations(entry.joints, rng.uniform(-1.0, 1.0, (count, 6)) + 0.8 * (s - 1))
        x, _, _ = predict(geometry, theta, q)
        qs.append(q)
        xs.append(x + rng.normal(0.0, NOISE, x.shape))
    return qs, xs


def test_the_combined_jacobian_is_the_finite_difference_of_its_predictions(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    combined = SessionGeometry(geometry, 3, ("base", "marker"))
    thetas = truths(geometry, MARKERS)
    theta = combined.combined(thetas)
    for s in range(3):  # the combined vector holds each session's own parameters
        np.testing.assert_array_equal(combined.session_theta(theta, s), thetas[s])
    rng = np.random.default_rng(1)
    q = session_configurations([robot.configurations(entry.joints, rng.uniform(-2, 2, (2, 6)))
                                for _ in range(3)])  # fmt: skip
    x0, R0, Y = combined.linearize(theta).evaluate_many(q)
    h = 1e-7
    for c in range(combined.size):
        step = theta.copy()
        step[c] += h
        x1, R1, _ = combined.linearize(step).evaluate_many(q)
        np.testing.assert_allclose((x1 - x0) / h, Y[:, :3, c], atol=2e-6)
        # orientation rows: the rotation vector of R1 R0^T in the measurement frame
        w = np.array([pin.log3(a @ b.T) for a, b in zip(R1, R0, strict=True)]) / h
        np.testing.assert_allclose(w, Y[:, 3:, c], atol=2e-6)
    assert combined.names.count("base.x@2") == 1 and "marker.z@3" in combined.names


def test_a_pooled_fit_predicts_every_session_better_than_its_own_fit(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    thetas = truths(geometry, [MARKERS[0]] * 3)  # one marker, three tracker stations
    qs, xs = sessions(entry, robot, geometry, thetas, 25, seed=2)
    combined, fit = fit_sessions(geometry, qs, xs, settings=KEEP_ALL)
    assert fit.rms < 1.2 * NOISE * np.sqrt(3)
    held = robot.configurations(entry.joints, np.random.default_rng(3).uniform(-2.5, 2.5, (200, 6)))
    for s in range(3):
        pooled = held_out_rms(geometry, combined.session_theta(fit.theta, s), thetas[s], held)
        single = fit_geometry(geometry, qs[s], xs[s], settings=KEEP_ALL)
        own = held_out_rms(geometry, single.theta, thetas[s], held)
        assert pooled < 3e-4 and pooled < 0.6 * own, (s, pooled, own)


def test_a_marker_per_session_is_fitted_when_asked(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    thetas = truths(geometry, MARKERS)  # the marker body mounted again each time
    qs, xs = sessions(entry, robot, geometry, thetas, 25, seed=4)
    _, shared = fit_sessions(geometry, qs, xs, settings=KEEP_ALL)
    combined, own = fit_sessions(geometry, qs, xs, per_session=("base", "marker"),
                                 settings=KEEP_ALL)  # fmt: skip
    assert own.rms < 1.2 * NOISE * np.sqrt(3) < 0.1 * shared.rms
    # a marker alone trades with the tool frame's origin (shared); how far the body moved from
    # one mounting to the next does not, and every session is predicted held out
    held = robot.configurations(entry.joints, np.random.default_rng(5).uniform(-2.5, 2.5, (200, 6)))
    first = geometry.marker_position(combined.session_theta(own.theta, 0))
    for s in range(3):
        theta = combined.session_theta(own.theta, s)
        moved = geometry.marker_position(theta) - first
        np.testing.assert_allclose(moved, np.subtract(MARKERS[s], MARKERS[0]), atol=5e-4)
        assert held_out_rms(geometry, theta, thetas[s], held) < 3e-4


def test_refusals(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    with pytest.raises(InvalidArgument, match="no marker"):
        SessionGeometry(GeometricModel(robot, "tool0", ["base.*"]), 2, ("base", "marker"))
    with pytest.raises(InvalidArgument, match="'base' and 'marker' only"):
        SessionGeometry(geometry, 2, ("offset",))
    combined = SessionGeometry(geometry, 2)
    q = np.hstack([robot.configurations(entry.joints, np.zeros((1, 6))), [[2.0]]])
    with pytest.raises(InvalidArgument, match="session index in 0..1"):
        combined.linearize(np.zeros(combined.size)).evaluate_many(q)


def write_session(path, entry, robot, geometry, theta, count, seed):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-2.5, 2.5, (count, 6))
    x, _, _ = predict(geometry, theta, robot.configurations(entry.joints, angles))
    log = MeasurementLog(np.arange(count, dtype=float), tuple(entry.joints), angles,
                         ("x", "y", "z"), x + rng.normal(0.0, NOISE, x.shape))  # fmt: skip
    return log.write(path)


def test_identify_sessions_writes_one_urdf_and_a_frames_file_per_session(ur5_full_model, tmp_path):
    entry, robot, geometry = ur5_full_model
    thetas = truths(geometry, [MARKERS[0]] * 3)[:2]
    paths = [write_session(tmp_path / f"station{s + 1}.csv", entry, robot, geometry, theta,
                           40, 10 + s) for s, theta in enumerate(thetas)]  # fmt: skip
    result = CliRunner().invoke(main, [
        "identify", "--urdf", str(entry.urdf_path), "--frame", "tool0", "--model", "full",
        "--session", str(paths[0]), "--session", str(paths[1]), "--prior-scale", "none",
        "--out", str(tmp_path / "out"),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "2 sessions, base per session" in result.output
    out = tmp_path / "out"
    report = json.loads((out / "report.json").read_text())
    assert report["sessions"] == ["station1", "station2"]
    by_model = report["cross_validated_rms_m_by_model"]  # the truth has every kind of error
    assert set(by_model) == {"translations", "offsets", "full"}
    assert by_model["full"] < 0.5 * min(by_model["translations"], by_model["offsets"])
    assert "cross-validated RMS by model [mm]" in result.output and "(best: full)" in result.output
    calibrated = Robot.from_urdf(out / "calibrated.urdf")
    for s, path in enumerate(paths):  # each station's frames with the one URDF: the noise
        check = check_calibration(calibrated, read_frames(out / f"frames_station{s + 1}.json"),
                                  read_log(path, robot=robot))  # fmt: skip
        assert check.rms_m < 1.2 * NOISE * np.sqrt(3)
    refused = CliRunner().invoke(main, [
        "identify", "--urdf", str(entry.urdf_path), "--frame", "tool0", "--session",
        str(paths[0]), "--log", str(paths[1]), "--out", str(tmp_path / "no"),
    ])  # fmt: skip
    assert refused.exit_code == 2 and "--log" in refused.output
    once = CliRunner().invoke(main, [
        "identify", "--urdf", str(entry.urdf_path), "--frame", "tool0", "--session",
        str(paths[0]), "--out", str(tmp_path / "no"),
    ])  # fmt: skip
    assert once.exit_code == 2 and "two or more sessions" in once.output


def test_orientations_in_some_sessions_only_are_refused_by_name(ur5_full_model, tmp_path):
    entry, robot, geometry = ur5_full_model
    thetas = truths(geometry, [MARKERS[0]] * 3)[:2]
    logs = [read_log(write_session(tmp_path / f"s{s}.csv", entry, robot, geometry, theta, 20, s),
                     robot=robot) for s, theta in enumerate(thetas)]  # fmt: skip
    first = logs[0]
    posed = MeasurementLog(first.t, first.joints, first.q, ("x", "y", "z", "rx", "ry", "rz"),
                           np.hstack([first.x, np.zeros((len(first.t), 3))]))  # fmt: skip
    with pytest.raises(InvalidArgument, match=r"\['posed'\] have orientations .* \['plain'\] do"):
        identify_sessions(robot, "tool0", [posed, logs[1]], ["posed", "plain"],
                          prior_scales=[None])  # fmt: skip


def test_pose_sessions_take_a_stated_orientation_weight_and_refuse_auto(ur5_full_model, tmp_path):
    entry, robot, geometry = ur5_full_model
    thetas = truths(geometry, [MARKERS[0]] * 3)[:2]
    paths = []
    for s, theta in enumerate(thetas):
        rng = np.random.default_rng(20 + s)
        angles = rng.uniform(-2.5, 2.5, (30, 6))
        x, R, _ = predict(geometry, theta, robot.configurations(entry.joints, angles))
        rotations = [pin.log3(Rk @ pin.exp3(rng.normal(0.0, 2e-4, 3))) for Rk in R]
        measured = np.hstack([x + rng.normal(0.0, NOISE, x.shape), rotations])
        log = MeasurementLog(np.arange(30.0), tuple(entry.joints), angles,
                             ("x", "y", "z", "rx", "ry", "rz"), measured)  # fmt: skip
        paths.append(log.write(tmp_path / f"pose{s}.csv"))
    args = ["identify", "--urdf", str(entry.urdf_path), "--frame", "tool0", "--model", "full",
            "--session", str(paths[0]), "--session", str(paths[1]),
            "--prior-scale", "none"]  # fmt: skip
    for weight, expected in ((None, 0.1), ("0.5", 0.5)):
        extra = [] if weight is None else ["--orientation-weight", weight]
        out = tmp_path / f"out{expected}"
        result = CliRunner().invoke(main, [*args, *extra, "--out", str(out)])
        assert result.exit_code == 0, result.output
        report = json.loads((out / "report.json").read_text())
        assert report["orientation_weight_m_per_rad"] == expected
    refused = CliRunner().invoke(main, [*args, "--orientation-weight", "auto", "--out",
                                        str(tmp_path / "auto")])  # fmt: skip
    assert refused.exit_code == 2 and "'auto' goes with one --log" in refused.output
    positions = identify_sessions(robot, "tool0", [read_log(write_session(
        tmp_path / f"p{s}.csv", entry, robot, geometry, theta, 20, s), robot=robot)
        for s, theta in enumerate(thetas)], ["a", "b"], prior_scales=[None])  # fmt: skip
    assert positions.orientation_weight is None


def test_a_pooled_fit_stopped_at_the_step_limit_says_so(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    thetas = truths(geometry, [MARKERS[0]] * 3)
    qs, xs = sessions(entry, robot, geometry, thetas, 20, seed=4)
    logs = [MeasurementLog(np.arange(len(x), dtype=float), tuple(entry.joints),
                           np.asarray(q)[:, :6], ("x", "y", "z"), x)
            for q, x in zip(qs, xs, strict=True)]  # fmt: skip
    names = ["a", "b", "c"]
    done = identify_sessions(robot, "tool0", logs, names, prior_scales=(None,), compare=False)
    assert done.fit.converged and done.summary()["converged"] is True
    assert not any("Gauss-Newton steps" in w for w in done.warnings)
    stopped = identify_sessions(robot, "tool0", logs, names, prior_scales=(None,), compare=False,
                                settings=FitSettings(max_iterations=1))  # fmt: skip
    (warning,) = [w for w in stopped.warnings if "Gauss-Newton steps" in w]
    assert "stopped at 1 Gauss-Newton steps" in warning
    assert stopped.summary()["warnings"] == stopped.warnings and not stopped.fit.converged
