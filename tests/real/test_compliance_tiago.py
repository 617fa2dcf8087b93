"""examples/real/compliance_tiago.py on synthetic TIAGo sessions (no real data needed).

example-robot-data's TIAGo whose arm_2 and arm_3 yield under gravity (stiffnesses 2000 and
1000 Nm/rad, about what docs/real-data.md section 14 finds on the real arm), with a geometric
error, a tracker frame and a marker; two sessions of 60 postures in the joint limits, 0.1 mm
noise. Trained on either, the compliant model must be better held out than the rigid one, at
the noise, with the compliances recovered, and the written files with the calibrated URDF's
own torques must stay within a fraction of a millimetre of the identified model.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptkin.calibration.geometric_fit import predict
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

REAL = Path(__file__).resolve().parents[2] / "examples" / "real"
JOINTS = ("torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8)))
TRUE = {"arm_2_joint": -5e-4, "arm_3_joint": -1e-3}  # [rad/Nm]
NOISE = 1e-4  # [m]


def load(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(name, REAL / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    urdf = load("figaroh_tiago").default_urdf()
    robot = Robot.from_urdf(urdf)
    frame = "wrist_ft_tool_link"
    geometry = GeometricModel(robot, frame, preset_names(robot, frame, "offsets", True, True, True))
    rng = np.random.default_rng(21)
    theta = np.zeros(geometry.size)
    for k, p in enumerate(geometry.parameters):
        if p.kind == "translation" and p.owner.startswith("arm_"):
            theta[k] = rng.normal(0.0, 1e-3)
        elif p.kind == "offset" and p.owner.startswith("arm_"):
            theta[k] = rng.normal(0.0, 5e-3)
        elif p.kind == "base":
            theta[k] = (0.01, 0.2, -0.33, 0.007, 0.007, -0.005)[p.axis]
        elif p.kind == "marker":
            theta[k] = (0.065, 0.001, 0.068)[p.axis]
    for joint, value in TRUE.items():
        theta[geometry.names.index(f"{joint}.compliance")] = value
    model = robot.model
    ids = [robot.joint_id(j) for j in JOINTS]
    lower = np.array([max(model.lowerPositionLimit[model.joints[j].idx_q], -2.5) for j in ids])
    upper = np.array([min(model.upperPositionLimit[model.joints[j].idx_q], 2.5) for j in ids])
    folder = tmp_path_factory.mktemp("sessions")
    paths = []
    for name, seed in (("synthetic_2021-01-01", 1), ("synthetic_2021-01-02", 2)):
        draw = np.random.default_rng(seed)
        angles = lower + (upper - lower) * draw.uniform(0.1, 0.9, size=(60, len(ids)))
        q = robot.configurations(list(JOINTS), angles)
        x, _, _ = predict(geometry, theta, q)
        measured = x + draw.normal(0.0, NOISE, x.shape)
        rows = [",".join(["t", *JOINTS, "x", "y", "z"])]
        rows += [",".join(repr(float(v)) for v in (k, *angles[k], *measured[k])) for k in range(60)]
        path = folder / f"{name}_static_postures.log.csv"
        path.write_text("\n".join(rows) + "\n")
        paths.append(path)
    return urdf, paths


def test_the_compliant_model_finds_the_compliances_and_predicts_better(sessions, tmp_path):
    urdf, paths = sessions
    script = load("compliance_tiago")
    results = script.main([str(urdf), *map(str, paths), "--json", str(tmp_path / "out.json")])
    assert (tmp_path / "out.json").exists()
    for train, rows in results.items():
        rigid, compliant = rows["full"], rows["full + compliance"]
        (held_rigid,) = rigid["held_out_mm"].values()
        (held_compliant,) = compliant["held_out_mm"].values()
        assert held_compliant < 0.25 < held_rigid, train  # the noise is 0.17 mm in 3-D
        for joint, value in TRUE.items():
            fitted = compliant["compliance_mrad_per_Nm"][joint] * 1e-3
            assert fitted == pytest.approx(value, rel=0.1), (train, joint)
        assert compliant["reload_own_torques_max_mm"] < 0.5
        assert compliant["score_mm"] < rigid["score_mm"]  # the training postures see it too


def test_identify_tiago_every_scale_with_compliances_and_the_relaxed_fit(sessions, capsys):
    urdf, paths = sessions
    script = load("identify_tiago")
    robot = Robot.from_urdf(urdf)
    train, test = (script.read_log(p, robot=robot) for p in paths)
    script.every_scale(robot, train, {"other": test}, [None], True, True)
    lines = capsys.readouterr().out.splitlines()
    plain = [line for line in lines if line.startswith("  scale")]
    relaxed = [line for line in lines if line.startswith("    relaxed")]
    assert len(plain) == len(relaxed) == 1
    held = [float(re.search(r"other ([0-9.]+)", line).group(1)) for line in plain + relaxed]
    assert held[0] < 0.25  # the compliant model without priors: the noise (0.17 mm in 3-D)
    assert "0 held" in relaxed[0] and held[1] == pytest.approx(held[0], abs=0.01)
