"""The whole batch path on an arm of our own, against a truth made without adaptkin.

The arm (``tests/data/test_odd_gantry.urdf``): a prismatic rail, an oblique joint axis, a
negative continuous axis, two wrist axes 0.1 rad from parallel, a fixed mount joint with a
rotation and a tool with rpy. The truth is Pinocchio on an edited copy of the URDF (origins
moved 2 mm and 5 mrad, a marker joint added), joint zeros 10 mrad off and a tracker 1.9 m away
and turned 2.2 rad; the postures are measured with 0.1 mm noise. ``adaptkin identify --model
full --base --marker`` must then predict held-out postures at the noise and, exported as
``calibrated.urdf`` + ``frames.json`` and read back by Pinocchio alone, the true arm over its
whole joint range.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main

URDF = Path(__file__).parents[1] / "data" / "test_odd_gantry.urdf"
JOINTS = ["rail", "j1", "j2", "j3", "j4", "j5"]
LOWER = np.array([-0.4, -2.8, -1.6, -2.0, -2.5, -np.pi])
NOISE = 1e-4  # [m] per axis
TRACKER = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.05, 2.2), np.array([1.8, -0.6, 0.9]))
MARKER = np.array([0.03, -0.025, 0.05])


def true_model(seed: int) -> tuple[pin.Model, np.ndarray]:
    """The edited URDF's model (with ``marker_link``) and the joint zero offsets."""
    rng = np.random.default_rng(seed)
    root = ET.parse(URDF).getroot()
    for joint in root.iter("joint"):
        origin = joint.find("origin")
        xyz = np.array([float(v) for v in origin.get("xyz").split()]) + rng.normal(0, 2e-3, 3)
        R = pin.rpy.rpyToMatrix(*[float(v) for v in origin.get("rpy").split()])
        R = R @ pin.exp3(rng.normal(0, 5e-3, 3))
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        origin.set("rpy", " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(R)))
    ET.SubElement(root, "link", name="marker_link")
    marker = ET.SubElement(root, "joint", name="marker_joint", type="fixed")
    ET.SubElement(marker, "parent", link="tool")
    ET.SubElement(marker, "child", link="marker_link")
    ET.SubElement(marker, "origin", xyz=" ".join(map(str, MARKER)), rpy="0 0 0")
    offsets = rng.normal(0, 1e-2, 6)
    offsets[0] = 1e-3  # the rail's [m]
    return pin.buildModelFromXML(ET.tostring(root, encoding="unicode")), offsets


def configuration(model: pin.Model, values: np.ndarray) -> np.ndarray:
    q = np.zeros(model.nq)
    for name, value in zip(JOINTS, values, strict=True):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q[joint.idx_q] = value
    return q


def measured(model: pin.Model, offsets: np.ndarray, measured_q: np.ndarray) -> np.ndarray:
    """The tracker's reading of the marker at the measured joint positions (K, 6)."""
    data, frame = model.createData(), model.getFrameId("marker_link")
    out = []
    for values in measured_q:
        pin.framesForwardKinematics(model, data, configuration(model, values + offsets))
        out.append(TRACKER.act(data.oMf[frame].translation))
    return np.array(out)


def write_postures(path: Path, model, offsets, count: int, scale: float, seed: int) -> Path:
    rng = np.random.default_rng(seed)
    q = rng.uniform(LOWER * scale, -LOWER * scale, (count, 6))
    x = measured(model, offsets, q) + rng.normal(0.0, NOISE, (count, 3))
    rows = ["t," + ",".join(JOINTS) + ",x,y,z"]
    rows += [",".join(repr(float(v)) for v in (k, *q[k], *x[k])) for k in range(count)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("odd_gantry")
    model, offsets = true_model(seed=0)
    train = write_postures(folder / "train.csv", model, offsets, 60, 0.8, seed=1)
    held = write_postures(folder / "held.csv", model, offsets, 40, 1.0, seed=2)
    result = CliRunner().invoke(main, [
        "identify", "--urdf", str(URDF), "--log", str(train), "--frame", "tool", "--model",
        "full", "--base", "--marker", "--validate", str(held), "--out", str(folder / "out"),
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    return model, offsets, folder, result.output


def test_held_out_postures_are_predicted_at_the_noise(calibrated):
    _, _, folder, output = calibrated
    report = json.loads((folder / "out" / "report.json").read_text())
    # the norm of three axes of noise is 0.173 mm RMS
    assert report["held_out_rms_m"] < 1.15 * NOISE * np.sqrt(3)
    assert f"held-out RMS on held.csv: {report['held_out_rms_m'] * 1e3:.4f} mm" in output
    by_model = report["cross_validated_rms_m_by_model"]
    assert min(by_model, key=by_model.get) == "full"


def test_the_exported_calibration_is_the_true_arm_over_the_whole_range(calibrated):
    model, offsets, folder, _ = calibrated
    frames = json.loads((folder / "out" / "frames.json").read_text())
    base = pin.SE3(pin.rpy.rpyToMatrix(*frames["base"]["rpy"]), np.array(frames["base"]["xyz"]))
    marker = np.array(frames["marker"]["xyz"])
    calibrated_model = pin.buildModelFromUrdf(str(folder / "out" / "calibrated.urdf"))
    data = calibrated_model.createData()
    frame = calibrated_model.getFrameId(frames["marker"]["frame"], pin.FrameType.BODY)
    q = np.random.default_rng(5).uniform(LOWER, -LOWER, (500, 6))
    truth = measured(model, offsets, q)
    errors = []
    for values, x in zip(q, truth, strict=True):
        pin.framesForwardKinematics(calibrated_model, data, configuration(calibrated_model, values))
        errors.append(np.linalg.norm(base.act(data.oMf[frame].act(marker)) - x))
    errors = np.array(errors)
    # 60 postures of 0.1 mm noise: the calibration's own error is about half the noise
    assert np.sqrt(np.mean(errors**2)) < 1.5e-4 and errors.max() < 4e-4
