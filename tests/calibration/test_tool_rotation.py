"""The measured body's axes on a pose log: a frame of the fit, started in closed form, no prior.

A tracked rigid body or a camera is mounted on the tool at any angle. On a pose log that angle
is carried by the origin rotations of the tool's fixed joints (``tool_rotations``); with priors
of a few mrad on them, as on every other origin rotation, a fit would pull a half-radian
mounting towards zero and spoil the joints' parameters with it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.geometric_directions import pivot_keys, tool_rotations
from adaptkin.calibration.geometric_fit import PRIOR_SIGMAS, FitSettings, fit_geometry, predict
from adaptkin.calibration.geometric_registration import nearest_rotation, registered_tool
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

FRAME = "tool0"
TOOL_JOINT = "wrist_3_link-tool0_fixed_joint"
MOUNTING = np.array([1.2, -0.9, 1.3])  # [rad], |w| = 1.99 rad: the body's axes on tool0


@pytest.fixture(scope="module")
def ur5_pose():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    geometry = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, True))
    rng = np.random.default_rng(7)
    theta = np.zeros(geometry.size)
    for k, parameter in enumerate(geometry.parameters):
        scale = {"translation": 2e-3, "rotation": 2e-3, "offset": 5e-3, "base": 0.05}
        theta[k] = rng.normal(0.0, scale.get(parameter.kind, 0.02))
    for a, axis in enumerate(("rx", "ry", "rz")):
        theta[geometry.names.index(f"{TOOL_JOINT}.{axis}")] = MOUNTING[a]
    q = np.random.default_rng(8).uniform(-np.pi, np.pi, (80, robot.model.nq))
    x, R, _ = predict(geometry, theta, q)
    return robot, geometry, theta, q, x, R


def test_the_tool_rotations_are_the_fixed_joints_below_the_last_moving_joint(ur5_pose):
    robot, geometry = ur5_pose[:2]
    tool = tool_rotations(geometry)
    assert [geometry.names[k] for k in tool] == [f"{TOOL_JOINT}.r{a}" for a in "xyz"]
    keys = pivot_keys(geometry)
    kinds = np.array([p.kind for p in geometry.parameters])
    assert np.all(keys[np.isin(kinds, ("base", "marker"))] == 0) and np.all(keys[tool] == 1)
    assert keys[np.setdiff1d(np.arange(geometry.size), tool)].max() > 1
    # without the marker the tool's fixed joints are the arm's geometry: no special class
    bare = GeometricModel(robot, FRAME, preset_names(robot, FRAME, "full", True, False))
    assert tool_rotations(bare) == []


def test_the_closed_form_start_finds_the_mounting_whatever_its_angle(ur5_pose):
    _, geometry, theta, q, _, R = ur5_pose
    start = np.zeros(geometry.size)
    tool = tool_rotations(geometry)
    turned = registered_tool(geometry, start, q, R, tool)
    found = pin.exp3(turned[tool])
    # the other parameters are off by mrad, so the start is off by about as much, not by 2 rad
    assert np.linalg.norm(pin.log3(found.T @ pin.exp3(MOUNTING))) < 0.05
    assert np.array_equal(np.delete(turned, tool), np.delete(start, tool))  # nothing else moved
    A = np.random.default_rng(0).normal(size=(3, 3))
    C = nearest_rotation(A)
    assert np.allclose(C.T @ C, np.eye(3)) and np.linalg.det(C) > 0


def test_a_pose_fit_under_tight_priors_keeps_a_two_radian_mounting_exact(ur5_pose):
    robot, geometry, theta, q, x, R = ur5_pose
    priors = {kind: 0.01 * sigma for kind, sigma in PRIOR_SIGMAS.items()}  # 20 urad on rotations
    fit = fit_geometry(geometry, q, x, R, FitSettings(priors=priors))
    tool = tool_rotations(geometry)
    assert set(tool) <= set(fit.fitted)  # the mounting is fitted, whatever the priors
    error = pin.log3(pin.exp3(fit.theta[tool]).T @ pin.exp3(theta[tool]))
    # the joints' mrad errors are held towards nominal by these priors; the mounting is not,
    # so it is within the joints' error of the truth (a 20 urad prior would leave it ~2 rad off)
    assert np.linalg.norm(error) < 0.02
    plain = fit_geometry(geometry, q, x, R)  # noise-free, no priors: the exact model
    Q = np.random.default_rng(9).uniform(-np.pi, np.pi, (200, robot.model.nq))
    xa, Ra, _ = predict(geometry, plain.theta, Q)
    xb, Rb, _ = predict(geometry, theta, Q)
    assert np.max(np.linalg.norm(xa - xb, axis=1)) < 1e-9
    assert max(np.linalg.norm(pin.log3(a.T @ b)) for a, b in zip(Ra, Rb, strict=True)) < 1e-9


def test_on_a_position_log_the_tool_rotations_are_the_markers_and_never_fitted(ur5_pose):
    _, geometry, _, q, x, _ = ur5_pose
    fit = fit_geometry(geometry, q, x)
    tool = tool_rotations(geometry)
    assert not set(tool) & set(fit.identified) and np.all(fit.theta[tool] == 0.0)
    assert fit.rms < 1e-9  # the marker carries the mounting: the point is still exact
