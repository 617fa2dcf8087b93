"""examples/real/adaptkin_tiago.py on synthetic TIAGo postures (no real data needed).

example-robot-data's TIAGo with a known geometric error (joint-origin translations, zero
offsets, origin rotations), a tracker frame far from the URDF root and a marker off the tool
frame; postures drawn in the joint limits, measured with 0.1 mm noise. The script's functions
must fit every model class, the full model must recover the error (held out on other postures,
the residual is the noise), and the prior search and CV must run.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.robot import Robot

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "real" / "adaptkin_tiago.py"
NOISE = 1e-4  # [m]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("adaptkin_tiago", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["adaptkin_tiago"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def robot(script):
    return Robot.from_urdf(script.default_urdf())


def truth_theta(geometry: GeometricModel, seed: int) -> np.ndarray:
    """A plausible error on the moving joints: 2 mm, 3 mrad, 10 mrad; tracker and marker."""
    rng = np.random.default_rng(seed)
    theta = np.zeros(geometry.size)
    for k, p in enumerate(geometry.parameters):
        if p.owner not in ("base", "marker") and not p.owner.startswith(("arm_", "torso_lift")):
            continue  # fixed joints: redundant with their neighbours
        if p.kind == "translation":
            theta[k] = rng.normal(0.0, 2e-3)
        elif p.kind == "rotation":
            theta[k] = rng.normal(0.0, 3e-3)
        elif p.kind == "offset":
            theta[k] = rng.normal(0.0, 10e-3)
        elif p.kind == "base":
            theta[k] = (0.01, 0.2, -0.33, 0.007, 0.007, -0.005)[p.axis]
        else:
            theta[k] = (0.065, 0.001, 0.068)[p.axis]
    return theta


def synthetic_log(script, robot, geometry, theta, count, seed) -> MeasurementLog:
    """Postures of the eight logged joints within the limits, measured with noise."""
    rng = np.random.default_rng(seed)
    model = robot.model
    idx = [robot.joint_id(j) for j in script.JOINTS]
    lower = np.array([max(model.lowerPositionLimit[model.joints[j].idx_q], -2.5) for j in idx])
    upper = np.array([min(model.upperPositionLimit[model.joints[j].idx_q], 2.5) for j in idx])
    q = lower + (upper - lower) * rng.uniform(0.1, 0.9, size=(count, len(idx)))
    log = MeasurementLog(
        np.arange(count, dtype=float), script.JOINTS, q, ("x", "y", "z"), np.zeros((count, 3))
    )
    x = script.position_errors(geometry, theta, script.full_configurations(robot, log), 0.0)
    log.x = x + rng.normal(0.0, NOISE, size=x.shape)
    return log


def test_fits_recover_a_perturbed_tiago_held_out(script, robot):
    frame = script.TOOL_FRAME
    full = GeometricModel(robot, frame, script.model_names(robot, frame, "full"))
    theta = truth_theta(full, seed=1)
    train = synthetic_log(script, robot, full, theta, 50, seed=2)
    test = synthetic_log(script, robot, full, theta, 40, seed=3)
    grid = {"translation": (None, 3e-3), "rotation": (None,), "offset": (None, 30e-3)}
    lines = []
    results = script.run(
        robot, train, {"test": test}, models=("registration", "full"), frame=frame, folds=2,
        grid=grid, echo=lines.append,
    )  # fmt: skip
    script.print_tables(results, ["test"], 1, echo=lines.append)
    entries = results["models"]
    assert set(entries) == {"registration / plain", "full / plain", "full / cv priors"}
    plain = entries["full / plain"]
    # 4R + 2P + 3 = 33 identifiable directions with one point off the last axis
    assert plain["identified_at_fit"] == 33
    assert plain["train"]["rms_mm"] < 2.0 * NOISE * 1e3 * np.sqrt(3)
    assert plain["test"]["test"]["rms_mm"] < 3.0 * NOISE * 1e3 * np.sqrt(3)
    assert (
        entries["registration / plain"]["test"]["test"]["rms_mm"]
        > 5 * plain["test"]["test"]["rms_mm"]
    )
    chosen = entries["full / cv priors"]
    assert len(chosen["prior_scores"]) == 4 and set(chosen["priors"]) == set(grid)
    assert chosen["cv_rms_mm"] == min(s["cv_rms_mm"] for s in chosen["prior_scores"])
    assert results["comparison_cv_rms_mm"]["full"] == plain["cv_rms_mm"]
    # the prediction matches the truth away from the training postures
    predicted = script.position_errors(
        full, np.array(list(plain["theta"].values())),
        script.full_configurations(robot, test), 0.0,
    )  # fmt: skip
    truth = script.position_errors(full, theta, script.full_configurations(robot, test), 0.0)
    assert np.sqrt(np.mean(np.sum((predicted - truth) ** 2, axis=1))) < 2 * NOISE
    assert any("model comparison" in line for line in lines)


def test_folds_partition_and_prior_candidates(script):
    folds = script.fold_indices(37, 5, seed=0)
    assert sorted(np.concatenate(folds).tolist()) == list(range(37))
    assert [len(f) for f in folds] == [8, 8, 7, 7, 7]
    assert list(script.prior_candidates("registration")) == [{}]
    assert len(list(script.prior_candidates("offsets"))) == 25
    assert len(list(script.prior_candidates("full"))) == 125
    settings = script.settings_for({"translation": None, "rotation": 1e-3}, None)
    assert settings.priors == {"rotation": 1e-3} and settings.outlier_threshold is None
    assert script.settings_for({"translation": None}, 5.0).priors is None
    assert script.describe_priors({"translation": 3e-3, "offset": None}) == (
        "translation 3 mm, offset none"
    )


def test_registration_names_and_configurations(script, robot):
    frame = script.TOOL_FRAME
    assert script.model_names(robot, frame, "registration") == [
        "base.x", "base.y", "base.z", "base.rx", "base.ry", "base.rz",
        "marker.x", "marker.y", "marker.z",
    ]  # fmt: skip
    log = MeasurementLog(
        np.arange(2.0), script.JOINTS, np.full((2, 8), 0.1), ("x", "y", "z"), np.zeros((2, 3))
    )
    q = script.full_configurations(robot, log)
    assert q.shape == (2, robot.model.nq)
    torso = robot.model.joints[robot.joint_id("torso_lift_joint")].idx_q
    assert q[0, torso] == 0.1
    pose = robot.frame_pose(q[0], frame)
    assert isinstance(pose, pin.SE3)


def write_session(path: Path, log: MeasurementLog) -> Path:
    """The log as a static-posture session in FIGAROH's layout (x1, y1, z1, then joints)."""
    lines = [",".join(["x1", "y1", "z1", *log.joints])]
    lines += [",".join(repr(float(v)) for v in (*log.x[k], *log.q[k])) for k in range(len(log))]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_command_line_on_session_files(script, robot, tmp_path, capsys):
    frame = script.TOOL_FRAME
    full = GeometricModel(robot, frame, script.model_names(robot, frame, "full"))
    theta = truth_theta(full, seed=4)
    train = write_session(tmp_path / "train.csv", synthetic_log(script, robot, full, theta, 30, 5))
    test = write_session(tmp_path / "test.csv", synthetic_log(script, robot, full, theta, 10, 6))
    out = tmp_path / "out.json"
    results = script.main(
        [str(train), str(test), "--models", "registration,translations", "--no-cv",
         "--json", str(out)]
    )  # fmt: skip
    printed = capsys.readouterr().out
    assert "registration / plain" in printed and "translations / plain" in printed
    assert set(results["models"]) == {"registration / plain", "translations / plain"}
    assert results["models"]["translations / plain"]["cv_rms_mm"] is None
    assert out.is_file() and "test" in results["models"]["registration / plain"]["test"]


def test_diagnostics_maps_figaroh_names(robot):
    spec = importlib.util.spec_from_file_location(
        "adaptkin_tiago_diagnostics", SCRIPT.parent / "adaptkin_tiago_diagnostics.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    full = GeometricModel(robot, "wrist_ft_tool_link", module.A.model_names(
        robot, "wrist_ft_tool_link", "full"
    ))  # fmt: skip
    names = module.figaroh_names(
        full, ["base_px", "d_phiy_arm_1_joint", "d_pz_arm_5_joint", "offsetRZ_arm_2_joint",
               "pEEx_1"]
    )  # fmt: skip
    assert names[0] == "arm_1_joint.ry"
    # a joint-frame translation becomes the parent-frame one along the same direction
    axis = full._origins["arm_5_joint"].rotation[:, 2]
    assert names[1] == f"arm_5_joint.{'xyz'[int(np.argmax(np.abs(axis)))]}"
    assert names[2] == "arm_2_joint.offset"  # joint_offset's names: the zero offset
    assert names[3:] == module.A.model_names(robot, "wrist_ft_tool_link", "registration")


def test_re_registration_script_keeps_the_geometry_on_a_session_in_another_frame(
    script, robot, tmp_path, capsys
):
    # the arm calibrated on one session, judged on another whose tracker frame and marker body
    # differ (examples/real/reregister_tiago.py): re-registered, the full model predicts the
    # other session to the noise; nominal joints do not
    frame = script.TOOL_FRAME
    full = GeometricModel(robot, frame, script.model_names(robot, frame, "full"))
    theta = truth_theta(full, seed=7)
    train = synthetic_log(script, robot, full, theta, 60, seed=8)
    other = theta.copy()
    for k, p in enumerate(full.parameters):  # the world frame 1.3 m away, another body point
        if p.kind == "base":
            other[k] += (1.3, -0.2, 0.6, 0.02, -0.01, 0.8)[p.axis]
        elif p.kind == "marker":
            other[k] += (-0.03, 0.02, 0.01)[p.axis]
    test = synthetic_log(script, robot, full, other, 30, seed=9)
    train_path, test_path = tmp_path / "train.log.csv", tmp_path / "test.log.csv"
    train.write(train_path)
    test.write(test_path)
    figaroh = tmp_path / "figaroh.json"  # two of FIGAROH's names, as figaroh_tiago.py writes
    figaroh.write_text(
        '{"models": {"full_params": {"params": {"base_px": 0.0, '
        '"d_phiz_arm_5_joint": 0.0, "d_px_arm_4_joint": 0.0, "pEEx_1": 0.0}}, '
        '"joint_offset": {"params": {"offsetRZ_arm_4_joint": 0.0}}}}'
    )
    spec = importlib.util.spec_from_file_location(
        "reregister_tiago", SCRIPT.parent / "reregister_tiago.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main([str(script.default_urdf()), str(train_path), str(figaroh), str(test_path),
                 "--marker", "--out", str(tmp_path / "out")])  # fmt: skip
    printed = capsys.readouterr().out
    rms = {name: float(value) for name, value in re.findall(
        r"test.log.csv: (.+?): RMS ([0-9.]+) mm", printed)}  # fmt: skip
    assert set(rms) == {"registration", "FIGAROH full_params", "adaptkin full (default)"}
    assert rms["adaptkin full (default)"] < 2.0 * NOISE * 1e3 * np.sqrt(3)
    assert rms["registration"] > 5 * rms["adaptkin full (default)"]
    assert "FIGAROH full_params: 11 parameters fitted" in printed  # its two, base and marker
    # the marker body mounted again, the frame the same (a base body's): --keep-base re-fits
    # the marker only; every FIGAROH class asked for is a calibration of its own
    moved = theta.copy()
    for k, p in enumerate(full.parameters):
        if p.kind == "marker":
            moved[k] += (0.02, -0.01, 0.015)[p.axis]
    synthetic_log(script, robot, full, moved, 30, seed=10).write(test_path)
    module.main([str(script.default_urdf()), str(train_path), str(figaroh), str(test_path),
                 "--marker", "--keep-base", "--figaroh-models", "full_params,joint_offset",
                 "--out", str(tmp_path / "kept")])  # fmt: skip
    printed = capsys.readouterr().out
    rms = {name: float(value) for name, value in re.findall(
        r"test.log.csv: (.+?): RMS ([0-9.]+) mm", printed)}  # fmt: skip
    assert set(rms) == {"registration", "FIGAROH full_params", "FIGAROH joint_offset",
                        "adaptkin full (default)"}  # fmt: skip
    assert rms["adaptkin full (default)"] < 2.0 * NOISE * 1e3 * np.sqrt(3)
    assert "FIGAROH joint_offset: 10 parameters fitted" in printed  # one offset, base, marker
    with pytest.raises(SystemExit):
        module.main([str(script.default_urdf()), str(train_path), str(figaroh), str(test_path),
                     "--keep-base", "--out", str(tmp_path / "no")])  # fmt: skip
