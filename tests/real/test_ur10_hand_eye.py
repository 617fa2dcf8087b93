"""examples/real/ur10_hand_eye.py and figaroh_ur10.py on a synthetic hand-eye session.

example-robot-data's UR10 with a known full-model error, a board frame far from the root and a
camera off ``tool0`` and turned from its axes, 23 postures in FIGAROH's 6-D layout (``x1 ...
phiz1``, roll-pitch-yaw) with small noise: the protocol's folds must cover every row once; the
full model (adaptkin's, and FIGAROH's ``full_params``) must predict the held-out rows to the
noise while the registration cannot; the noise ratio estimated must be the one simulated; the
two tools' registrations, the same 12-parameter model at the same weight, must agree, and so must
FIGAROH's full_params sets fitted by either solver.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.geometric_fit import predict
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

TOOL_JOINT = "wrist_3_link-tool0_fixed_joint"  # example-robot-data's; figaroh-examples' differs
SIGMA_P, SIGMA_R = 2e-5, 4e-5  # [m], [rad]: a noise ratio of 0.5 m/rad


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    entry = get_robot("ur10")
    robot = Robot.from_urdf(entry.urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "full", True, True))
    rng = np.random.default_rng(7)
    theta = np.zeros(geometry.size)
    for k, p in enumerate(geometry.parameters):
        if p.kind == "base":
            theta[k] = (0.6, -0.4, 1.1, 0.3, -0.2, 1.4)[p.axis]
        elif p.kind == "marker":
            theta[k] = (0.03, -0.05, 0.09)[p.axis]
        elif p.owner == TOOL_JOINT and p.kind == "rotation":
            theta[k] = (0.4, -1.2, 0.7)[p.axis - 3]  # the camera turned from tool0
        elif p.owner in entry.joints:
            theta[k] = rng.normal(0.0, {"translation": 2e-3, "rotation": 4e-3,
                                        "offset": 8e-3}[p.kind])  # fmt: skip
    angles = rng.uniform(-2.0, 2.0, (23, 6))
    x, R, _ = predict(geometry, theta, robot.configurations(entry.joints, angles))
    x = x + rng.normal(0.0, SIGMA_P, x.shape)
    rpy = [pin.rpy.matrixToRpy(Rk @ pin.exp3(rng.normal(0.0, SIGMA_R, 3))) for Rk in R]
    path = tmp_path_factory.mktemp("ur10") / "calibration.csv"
    header = ["x1", "y1", "z1", "phix1", "phiy1", "phiz1", *entry.joints]
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in (*x[k], *rpy[k], *angles[k]))
                                  for k in range(23)]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return entry, path


def test_the_folds_hold_every_posture_out_once(load_example):
    folds = load_example("ur10_hand_eye").protocol_folds(23)
    assert [len(f) for f in folds] == [5, 5, 5, 4, 4]
    assert sorted(np.concatenate(folds).tolist()) == list(range(23))
    assert folds[0].tolist() == sorted(np.random.default_rng(0).permutation(23)[:5].tolist())


def test_adaptkin_full_model_predicts_held_out_poses_to_the_noise(load_example, session, capsys):
    entry, path = session
    results = load_example("ur10_hand_eye").main([
        str(entry.urdf_path), str(path), "--models", "registration,full", "--weights", "auto,0.5",
        "--tool-joint", TOOL_JOINT, "--prior-scale", "none",
    ])  # fmt: skip
    printed = capsys.readouterr().out
    assert "NOT the protocol's" in printed  # a synthetic file, not the frozen one
    by = {(r["model"], r["weight"]): r for r in results}
    full = by[("full", "auto")]
    assert full["position_rms_mm"] < 0.1 and full["orientation_rms_deg"] < 0.02
    assert by[("registration", 0.5)]["position_rms_mm"] > 1.0  # the joint errors stay
    weights = [f["orientation_weight"] for f in full["folds"]]
    np.testing.assert_allclose(weights, SIGMA_P / SIGMA_R, rtol=0.35)
    assert [len(f["held_out_rows"]) for f in full["folds"]] == [5, 5, 5, 4, 4]


def test_figaroh_on_the_same_folds_agrees_with_adaptkin(load_example, session):
    pytest.importorskip("figaroh")
    entry, path = session
    figaroh = load_example("figaroh_ur10").main([str(entry.urdf_path), str(path), "--models",
                                         "registration,full_params", "--adaptkin-refit",
                                         "--tool-joint", TOOL_JOINT])  # fmt: skip
    ours = load_example("ur10_hand_eye").main([str(entry.urdf_path), str(path), "--models",
                                       "registration", "--weights", "0.5", "--tool-joint",
                                       TOOL_JOINT, "--prior-scale", "none"])  # fmt: skip
    by = {r["model"]: r for r in figaroh}
    assert by["full_params"]["position_rms_mm"] < 0.1
    refit = by["full_params"]["adaptkin_refit"]  # FIGAROH's sets, adaptkin's solver
    assert refit["position_rms_mm"] == pytest.approx(by["full_params"]["position_rms_mm"],
                                                     rel=1e-3)  # fmt: skip
    assert by["registration"]["position_rms_mm"] > 1.0
    assert by["registration"]["position_rms_mm"] == pytest.approx(ours[0]["position_rms_mm"],
                                                                  rel=1e-5)  # fmt: skip
    assert by["registration"]["orientation_rms_deg"] == pytest.approx(
        ours[0]["orientation_rms_deg"], rel=1e-5)  # fmt: skip
