"""``report.html`` of the full geometric model (``identify --model``, ``simulate --model``):
residuals, parameters with their standard deviations, dependent parameters named, the
cross-validated model comparison and prior choice, held-out error, joint ranges."""

from __future__ import annotations

import numpy as np
from click.testing import CliRunner
from report_shots import orange_fraction, rendered_report

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import log_arrays
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot


def posture_log(robot, geometry, theta, count, seed, still=()):
    """Static postures (one row per pose) of the model at ``theta``, 0.1 mm noise; the joints
    ``still`` stay at 0.3 rad."""
    rng = np.random.default_rng(seed)
    names = list(robot.one_dof_joint_names)
    angles = rng.uniform(-2.5, 2.5, (count, len(names)))
    angles[:, list(still)] = 0.3
    log = MeasurementLog(np.arange(count, dtype=float), tuple(names), angles, ("x", "y", "z"),
                         np.zeros((count, 3)))  # fmt: skip
    q, _, _ = log_arrays(robot, log)
    x, _, _ = predict(geometry, theta, q)
    log.x[:] = x + rng.normal(0.0, 1e-4, x.shape)
    return log


def test_identify_model_full_writes_report_html(tmp_path) -> None:
    entry = get_robot("ur5")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "offsets", True))
    theta = np.random.default_rng(3).normal(0.0, 3e-3, geometry.size)
    train = posture_log(robot, geometry, theta, 40, 4, still=(5,))  # the last joint still
    held = posture_log(robot, geometry, theta, 30, 5)
    train.write(tmp_path / "train.csv")
    held.write(tmp_path / "held.csv")
    out = tmp_path / "out"
    done = CliRunner().invoke(main, [
        "identify", "--urdf", str(entry.urdf_path), "--log", str(tmp_path / "train.csv"),
        "--frame", "tool0", "--joints", ",".join(entry.joints), "--model", "offsets", "--base",
        "--validate",
        str(tmp_path / "held.csv"), "--out", str(out),
    ])  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "report.html" in done.output
    warned = [line for line in done.output.splitlines() if line.startswith("WARNING")]
    assert any(entry.joints[5] in line for line in warned)
    page = (out / "report.html").read_text()
    for text in ("Residuals per sample", "Identified parameters", "std [mm or mrad]",
                 "Identifiability", "Model comparison (cross-validated)", "prior scale",
                 "priors of the final fit", "Held-out error", "Joint ranges",
                 'id="range-warning"', "data:image/png;base64,"):  # fmt: skip
        assert text in page, text
    for preset in ("translations", "offsets", "full"):
        assert f'<td class="name">{preset}</td>' in page
    # the last joint did not move: its offset is dependent, named with what it moves with
    assert f"{entry.joints[5]}.offset" in page and "dependent, held: moves with" in page
    assert "http://" not in page and "https://" not in page and "<script" not in page

    image = rendered_report(out / "report.html", tmp_path / "report.png")
    # the calibrated residuals in orange, in the figure's area (not the warning box's border)
    figure = image.crop((100, 300, 700, 800))
    assert orange_fraction(figure) > 5e-4, "no residual plot"


def test_simulate_model_writes_report_html(tmp_path) -> None:
    out = tmp_path / "sim"
    done = CliRunner().invoke(main, [
        "simulate", "--robot", "ur5", "--model", "offsets", "--axes", "x,y,z,rx,ry,rz",
        "--duration", "1", "--rate", "250", "--no-plots", "--out", str(out),
    ])  # fmt: skip
    assert done.exit_code == 0, done.output
    page = (out / "report.html").read_text()
    for text in ("Residuals per sample", "error vs truth [mm or mrad]", "Identifiability",
                 "parameters identified by the motion of the run", "Held-out error", "online",
                 "Joint ranges", "data:image/png;base64,"):  # fmt: skip
        assert text in page, text
    assert "<script" not in page
