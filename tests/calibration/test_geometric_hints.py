"""Identifiability of the full geometric model with hints, on a small arm built here; the
informative-column rule; ``adaptkin identifiability --model``.

Each hint is checked by doing what it says: the counterfactual data (the orientation measured,
the marker moved, the joint moved, the base known) must identify more directions than the
data it was given for, and a parameter said to be a duplicate must stay dependent under all of
them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.calibration.geometric_directions import identifiable_columns, informative_columns
from adaptkin.calibration.geometric_identifiability import analyse_geometry
from adaptkin.calibration.geometric_lm import residuals as _residuals
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

LINK = '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" \
iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
JOINT = '<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>\
<origin xyz="{4}" rpy="{5}"/><axis xyz="{6}"/><limit lower="-3" upper="3" effort="1" \
velocity="1"/></joint>'


def three_joint_urdf(path):
    """j1 (vertical), j2 (horizontal), j3 (roll about the forearm), a tool on j3's axis."""
    links = "".join(LINK.format(n) for n in ("base_link", "l1", "l2", "l3", "tool"))
    joints = "".join([
        JOINT.format("j1", "revolute", "base_link", "l1", "0 0 0.1", "0 0 0", "0 0 1"),
        JOINT.format("j2", "revolute", "l1", "l2", "0 0 0.3", "0.1 0 0", "0 1 0"),
        JOINT.format("j3", "revolute", "l2", "l3", "0.3 0 0.02", "0 1.5708 0", "0 0 1"),
        JOINT.format("tool_joint", "fixed", "l3", "tool", "0 0 0.05", "0 0 0", "1 0 0"),
    ])  # fmt: skip
    path.write_text(f'<?xml version="1.0"?><robot name="three">{links}{joints}</robot>')
    return path


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    path = three_joint_urdf(tmp_path_factory.mktemp("arm") / "three.urdf")
    return path, Robot.from_urdf(path)


def configurations(robot, count, seed, still=None):
    q = np.random.default_rng(seed).uniform(-2.5, 2.5, (count, robot.model.nq))
    if still is not None:
        q[:, still] = 0.2
    return q


def rank(robot, names, q, marker=None, orientation=None):
    geometry = GeometricModel(robot, "tool", names, marker=marker)
    return len(analyse_geometry(geometry, q, orientation=orientation).base_parameters)


def test_each_hint_does_what_it_says(arm):
    _, robot = arm
    names = preset_names(robot, "tool", "full", base=True, marker=True)
    q = configurations(robot, 60, 0)
    report = analyse_geometry(GeometricModel(robot, "tool", names), q)
    r = len(report.base_parameters)
    # 4 R + 3 with the marker off the last axis (Everett et al.); here the point is on it, so
    # j3's rotation does not move it (its offset and origin rz have no effect) and of j3's two
    # tilts only one is seen: two fewer, the rank of the Jacobian's singular values
    geometry = GeometricModel(robot, "tool", names)
    _, J = _residuals(geometry, np.zeros(geometry.size), q, np.zeros((len(q), 3)), None, 0.1)
    singular = np.linalg.svd(J.reshape(-1, geometry.size), compute_uv=False)
    assert r == int(np.sum(singular > 1e-9 * singular[0])) == 4 * 3 + 3 - 2
    hints = {name: hint for name, (_, hint) in report.dependent.items()}
    assert set(hints) == set(names) - set(report.base_parameters)
    # the offset's column is round-off only: never identified (it was, scaled to unit norm)
    for name in ("j3.offset", "j3.rz"):
        assert report.dependent[name][0] == "never moves the measured quantities"
    # j3's tilt is seen through a marker off its axis, or the orientation
    assert "marker off the joint axis" in hints["j3.rx"] and "orientation" in hints["j3.rx"]
    assert rank(robot, names, q, marker=(0.05, 0.0, 0.0)) == r + 2
    assert rank(robot, names, q, orientation=0.1) > r
    # the vertical j1's offset is the base's yaw: identifiable once the base is known
    assert "base pose known" in hints["j1.offset"] and "base pose known" in hints["j1.x"]
    no_base = [n for n in names if not n.startswith("base.")]
    known = analyse_geometry(GeometricModel(robot, "tool", no_base), q).base_parameters
    assert {"j1.offset", "j1.x"} <= set(known)
    # the base and the marker carry what they can (they pivot first): a joint parameter that
    # duplicates one of them is identifiable once that frame is known
    assert hints["tool_joint.x"] == "needs the marker position known (not estimated)"
    # what no measurement of this point separates stays dependent under every counterfactual:
    # without the frames in the model, duplicates among the joints' own parameters
    joints_only = preset_names(robot, "tool", "full")
    alone = analyse_geometry(GeometricModel(robot, "tool", joints_only), q).dependent
    duplicates = [n for n, (_, h) in alone.items() if h.startswith("none")]
    six_d = analyse_geometry(GeometricModel(robot, "tool", joints_only), q, orientation=0.1)
    assert {"j1.rz", "tool_joint.z"} <= set(duplicates) <= set(six_d.dependent)


def test_a_joint_that_does_not_move_is_named(arm):
    _, robot = arm
    names = preset_names(robot, "tool", "offsets", base=False, marker=True)
    j3 = robot.model.joints[robot.joint_id("j3")].idx_q
    q = configurations(robot, 60, 1, still=j3)
    report = analyse_geometry(GeometricModel(robot, "tool", names), q)
    moved = [n for n, (_, h) in report.dependent.items() if "needs joint j3 to move" in h]
    assert moved
    assert rank(robot, names, configurations(robot, 60, 1)) > len(report.base_parameters)


def test_informative_columns_keep_what_the_data_determine_better_than_the_prior():
    rng = np.random.default_rng(2)
    J = rng.normal(size=(40, 4)) * np.array([1.0, 1.0, 1.0, 1e-3])  # a weak fourth column
    sigmas = np.array([np.inf, 1.0, 1.0, 1.0])
    fitted, weak = informative_columns(J, sigmas, noise=0.0, rcond=1e-9)
    assert sorted(fitted) == [0, 1, 2, 3] and not weak  # noise-free: every direction
    fitted, weak = informative_columns(J, sigmas, noise=0.05, rcond=1e-9)
    assert fitted[0] == 0 and sorted(fitted) == [0, 1, 2] and list(weak) == [3]
    # the reported ratio is the data's standard deviation in prior units, given the others
    residual = J[:, 3] - J[:, :3] @ np.linalg.lstsq(J[:, :3], J[:, 3], rcond=None)[0]
    assert weak[3] == pytest.approx(0.05 / np.linalg.norm(residual))
    # a looser prior (sigma 100) makes the weak column worth fitting
    fitted, _ = informative_columns(J, np.array([np.inf, 1, 1, 100.0]), 0.05, 1e-9)
    assert sorted(fitted) == [0, 1, 2, 3]
    # a structurally dependent column is never fitted, whatever its prior
    J[:, 3] = J[:, 1] - J[:, 2]
    fitted, weak = informative_columns(J, np.array([np.inf, 1, 1, 1e6]), 0.0, 1e-9)
    assert len(fitted) == 3 and 3 not in weak
    assert len(identifiable_columns(J, 1e-9)[0]) == 3


def test_identifiability_command_with_the_full_model(arm):
    path, _ = arm
    args = ["identifiability", "--urdf", str(path), "--frame", "tool", "--joints", "j1,j2,j3",
            "--model", "full", "--base", "--marker", "--samples", "40"]  # fmt: skip
    result = CliRunner().invoke(main, [*args, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["rank"] == 13 and np.isfinite(report["condition_number"])  # as above
    assert "marker off the joint axis" in report["dependent"]["j3.rx"]["hint"]
    assert report["dependent"]["j3.rz"]["moves_with"] == "never moves the measured quantities"
    text = CliRunner().invoke(main, args)
    assert text.exit_code == 0, text.output
    assert "13 of" in text.output and "would be identifiable if" in text.output
    assert "condition" in text.output
