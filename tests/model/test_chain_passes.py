"""The compiled chain kinematics (adaptkin._kernels.chain_passes) give Pinocchio's results.

``ChainPasses`` (the batch fit's poses and kinematic regressors) against Pinocchio's pass on arms
with revolute, continuous (the Kinova) and prismatic joints and on a chain with a mimic joint
(where it must fall back); the mimic model's regressor blocks against Pinocchio's regressor on
the same model without mimic; and the information sums' ``gram_products`` against the entry by
entry sums it replaced, bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin._kernels.information import gram_products
from adaptkin.arms.setup import load_robot
from adaptkin.calibration.identifiability import chain_parameter_names
from adaptkin.model.chain_passes import ChainPasses
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

DATA = Path(__file__).parents[1] / "data"
FINGERS = DATA / "test_mimic_fingers.urdf"


def _robot(name: str) -> Robot:
    return Robot.from_urdf(DATA / name) if name.endswith(".urdf") else load_robot(name)


def _configurations(robot: Robot, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    names = robot.one_dof_joint_names
    return robot.configurations(names, rng.uniform(-3.0, 3.0, size=(count, len(names))))


@pytest.mark.parametrize(
    "name, frame",
    [("ur5", "tool0"), ("kinova", "j2s6s200_end_effector"), ("panda", "panda_hand"),
     ("test_tilted_prismatic.urdf", None)],
)  # fmt: skip
def test_the_compiled_passes_equal_pinocchios_on_a_perturbed_model(name, frame):
    robot = _robot(name)
    frame = frame or robot.model.frames[robot.model.nframes - 1].name
    geometry = GeometricModel(robot, frame, preset_names(robot, frame, "full", True, True))
    theta = np.random.default_rng(3).normal(0.0, 0.02, geometry.size)
    lin = geometry.linearize(theta)
    chain = ChainPasses(lin.model, lin.frame_id, lin.pinocchio_pass, geometry.joint_motions)
    assert chain.compiled
    q = _configurations(robot, 40, 4)
    H, K = chain.passes(q)
    x, R, Y = lin.evaluate_many(q)
    for k in range(len(q)):
        _, K_pin, H_pin = lin.pinocchio_pass(q[k])
        np.testing.assert_allclose(H[k], H_pin, rtol=0, atol=1e-12)
        np.testing.assert_allclose(K[k], K_pin, rtol=0, atol=1e-12)
        m = lin.evaluate(q[k])
        for ours, theirs in ((x[k], m.x), (R[k], m.R), (Y[k], m.Y)):
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)


def test_a_chain_through_a_mimic_joint_falls_back_to_pinocchio():
    robot = Robot.from_urdf(FINGERS)
    geometry = GeometricModel(robot, "tip_b", preset_names(robot, "tip_b", "full", False, False))
    lin = geometry.linearize(np.full(geometry.size, 0.01))
    chain = ChainPasses(lin.model, lin.frame_id, lin.pinocchio_pass)
    assert not chain.compiled  # finger_b_joint mimics finger_a_joint on the chain to tip_b
    q = _configurations(robot, 5, 5)
    H, K = chain.passes(q)
    for k in range(len(q)):
        _, K_pin, H_pin = lin.pinocchio_pass(q[k])
        np.testing.assert_array_equal(H[k], H_pin)
        np.testing.assert_array_equal(K[k], K_pin)


def test_the_mimic_models_regressor_blocks_are_pinocchios():
    # Pinocchio refuses the regressor on the mimic model; the model without mimic has the same
    # placements, and its regressor's translation blocks are what the kernel writes
    robot = Robot.from_urdf(FINGERS)
    plain = pin.buildModelFromUrdf(str(FINGERS))
    data = plain.createData()
    joints = ["joint1", "joint2", "joint3", "finger_a_joint"]
    parameters = ParameterSet(robot, chain_parameter_names(robot, "tip_a"))
    task = Task.create(robot, "tip_a", "x,y,z", joints, square=False)
    regressor = KinematicRegressor(robot, parameters, task)
    fid = plain.getFrameId("tip_a")
    rng = np.random.default_rng(6)
    written = 0
    for _ in range(10):
        angles = rng.uniform(-3.0, 3.0, 4)
        _, _, K = regressor.pinocchio_pass(robot.configurations(joints, angles[None])[0])
        q = np.r_[angles, -1.5 * angles[3] + 0.1]  # finger_b follows finger_a
        pin.computeFrameJacobian(plain, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        expected = pin.computeFrameKinematicRegressor(plain, data, fid, pin.LOCAL_WORLD_ALIGNED)
        for col in range(0, K.shape[1], 6):
            block = K[:3, col : col + 3]
            if np.any(block):  # the blocks the regressor reads; the others stay zero
                np.testing.assert_allclose(block, expected[:3, col : col + 3], atol=1e-14)
                written += 1
    assert written >= 10


def test_gram_products_equal_the_entry_by_entry_sums_bit_for_bit():
    rng = np.random.default_rng(7)
    for m, p in ((2, 2), (3, 9), (6, 15), (6, 54)):
        W, X = rng.normal(size=(m, p)), rng.normal(size=m)
        rows = np.sort(rng.choice(m, size=max(1, m - 1), replace=False)).astype(np.int64)
        G, g = np.empty((p, p)), np.empty(p)
        gram_products(W, X, rows, G, g)
        expected_G, expected_g = np.empty((p, p)), np.empty(p)
        for a in range(p):
            total = 0.0
            for r in rows:
                total += W[r, a] * X[r]
            expected_g[a] = total
            for c in range(p):
                total = 0.0
                for r in rows:
                    total += W[r, a] * W[r, c]
                expected_G[a, c] = total
        assert np.array_equal(G, expected_G) and np.array_equal(g, expected_g)
        assert np.array_equal(G, G.T)
