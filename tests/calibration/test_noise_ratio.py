"""The noise ratio of 6-D pose logs (adaptkin.calibration.noise_ratio): read off a fit's
residuals with each kind of row's degrees of freedom, estimated by iterated fits, and used or
warned of by identify_geometry. Seeded synthetic UR5 pose postures with known noise."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.calibration.geometric_lm import residuals
from adaptkin.calibration.noise_ratio import estimate_orientation_weight, residual_ratio
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import MeasurementLog

SIGMA_P, SIGMA_R = 5e-4, 1e-3  # [m], [rad] per component: a ratio of 0.5 m/rad


def poses(ur5_full_model, count, seed, sigma_r=SIGMA_R):
    """Postures of a perturbed UR5 measured with SIGMA_P, ``sigma_r`` noise: (q, x, R,
    angles)."""
    entry, robot, geometry = ur5_full_model
    rng = np.random.default_rng(seed)
    theta = rng.normal(0.0, 2e-3, geometry.size)
    angles = rng.uniform(-2.5, 2.5, (count, 6))
    q = robot.configurations(entry.joints, angles)
    x, R, _ = predict(geometry, theta, q)
    x = x + rng.normal(0.0, SIGMA_P, x.shape)
    R = np.array([Rk @ pin.exp3(rng.normal(0.0, sigma_r, 3)) for Rk in R])
    return q, x, R, angles


def test_the_estimated_weight_is_the_noise_ratio_from_any_start(ur5_full_model):
    geometry = ur5_full_model[2]
    q, x, R, _ = poses(ur5_full_model, 150, 0)
    for start in (0.1, 5.0):
        ratio = estimate_orientation_weight(
            geometry, q, x, R, FitSettings(orientation_weight=start)
        )
        assert ratio.weight == pytest.approx(SIGMA_P / SIGMA_R, rel=0.08)
        assert ratio.sigma_position == pytest.approx(SIGMA_P, rel=0.08)
        assert ratio.sigma_orientation == pytest.approx(SIGMA_R, rel=0.08)
        assert 1 <= ratio.iterations <= 6


def test_each_kind_of_row_keeps_its_degrees_of_freedom(ur5_full_model):
    # 20 postures, 60 rows of each kind, 30 fitted columns: dividing by the rows would read
    # both noises about 15 % low; the leverage split gives them back
    geometry = ur5_full_model[2]
    ours, rows = [], []
    for seed in range(12):
        q, x, R, _ = poses(ur5_full_model, 20, seed)
        fit = fit_geometry(geometry, q, x, R, FitSettings(orientation_weight=0.5), statistics=False)
        ratio = residual_ratio(geometry, fit, q, x, R, 0.5)
        r, _ = residuals(geometry, fit.theta, q, x, R, 0.5)
        ours.append((ratio.sigma_position, ratio.sigma_orientation))
        rows.append((np.sqrt(np.mean(r[:, :3] ** 2)), np.sqrt(np.mean((r[:, 3:] / 0.5) ** 2))))
    ours_rms, rows_rms = (
        np.sqrt(np.mean(np.square(ours), axis=0)),
        np.sqrt(np.mean(np.square(rows), axis=0)),
    )
    np.testing.assert_allclose(ours_rms, [SIGMA_P, SIGMA_R], rtol=0.06)
    assert np.all(rows_rms < 0.9 * np.array([SIGMA_P, SIGMA_R]))


def test_identify_warns_of_a_stated_weight_far_from_the_data_and_auto_uses_the_estimate(
    ur5_full_model,
):
    entry, robot, _ = ur5_full_model
    # orientation noise 100 times smaller than the default ratio (0.1 m/rad) assumes
    q, x, R, angles = poses(ur5_full_model, 60, 1, sigma_r=0.5e-4)
    log = MeasurementLog(np.arange(60.0), tuple(entry.joints), angles,
                         ("x", "y", "z", "rx", "ry", "rz"),
                         np.hstack([x, [pin.log3(Rk) for Rk in R]]))  # fmt: skip
    stated = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False)
    assert stated.orientation_weight == 0.1 and not stated.weight_estimated
    assert any("orientation rows weighted 0.1 m/rad, but the fit's residuals have" in w
               for w in stated.warnings)  # fmt: skip
    auto = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False,
                             orientation_weight="auto")  # fmt: skip
    assert auto.weight_estimated and auto.orientation_weight == auto.noise_ratio.weight
    assert auto.orientation_weight == pytest.approx(SIGMA_P / 0.5e-4, rel=0.15)
    assert not any("orientation rows weighted" in w for w in auto.warnings)
    summary = auto.summary()
    assert summary["orientation_weight_estimated"] is True
    assert summary["noise_ratio"]["orientation_weight_m_per_rad"] == auto.orientation_weight
    given = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False,
                              orientation_weight=2.0)  # fmt: skip
    assert given.orientation_weight == 2.0
    with pytest.raises(InvalidArgument, match="a noise ratio > 0"):
        identify_geometry(robot, "tool0", log, orientation_weight=-1.0)
    positions = MeasurementLog(log.t, log.joints, log.q, ("x", "y", "z"), log.x[:, :3])
    with pytest.raises(InvalidArgument, match="'auto' needs a 6-D pose log"):
        identify_geometry(robot, "tool0", positions, orientation_weight="auto")
    assert identify_geometry(robot, "tool0", positions, prior_scales=(None,),
                             compare=False).noise_ratio is None  # fmt: skip


def test_cli_orientation_weight(tmp_path, ur5_full_model):
    entry, _, _ = ur5_full_model
    q, x, R, angles = poses(ur5_full_model, 30, 3)
    log = MeasurementLog(np.arange(30.0), tuple(entry.joints), angles,
                         ("x", "y", "z", "rx", "ry", "rz"),
                         np.hstack([x, [pin.log3(Rk) for Rk in R]]))  # fmt: skip
    path = log.write(tmp_path / "pose.csv")
    args = ["identify", "--urdf", str(entry.urdf_path), "--log", str(path), "--frame", "tool0",
            "--model", "full", "--base", "--marker", "--prior-scale", "none"]  # fmt: skip
    result = CliRunner().invoke(main, [*args, "--orientation-weight", "auto", "--validate",
                                       str(path), "--out", str(tmp_path / "a")])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "m/rad (estimated)" in result.output and "orientation" in result.output
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert report["orientation_weight_m_per_rad"] == pytest.approx(0.5, rel=0.25)
    assert report["held_out_orientation_rms_rad"] < 3 * SIGMA_R
    for bad in ("0", "-2", "heavy"):
        refused = CliRunner().invoke(main, [*args, "--orientation-weight", bad, "--out",
                                            str(tmp_path / "b")])  # fmt: skip
        assert refused.exit_code == 2 and "--orientation-weight" in refused.output, bad
    translations = CliRunner().invoke(main, ["identify", "--urdf", str(entry.urdf_path), "--log",
                                             str(path), "--frame", "tool0", "--orientation-weight",
                                             "auto", "--out", str(tmp_path / "c")])  # fmt: skip
    assert translations.exit_code == 2 and "--orientation-weight" in translations.output


def test_noise_free_poses_have_no_ratio_to_read_or_warn_of(ur5_full_model):
    entry, robot, geometry = ur5_full_model
    q, x, R, angles = poses(ur5_full_model, 40, 4)
    x, R, _ = predict(geometry, np.zeros(geometry.size), q)  # the nominal arm, exactly
    log = MeasurementLog(np.arange(40.0), tuple(entry.joints), angles,
                         ("x", "y", "z", "rx", "ry", "rz"),
                         np.hstack([x, [pin.log3(Rk) for Rk in R]]))  # fmt: skip
    exact = identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False)
    assert exact.fit.rms < 1e-9 and exact.noise_ratio is None and exact.warnings == []
    with pytest.raises(InvalidArgument, match="noise-free data have no noise ratio"):
        identify_geometry(robot, "tool0", log, prior_scales=(None,), compare=False,
                          orientation_weight="auto")  # fmt: skip
