"""The full geometric model: its theta-Jacobian and q-Jacobian against finite differences, and
its offsets against shifted joint positions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.exceptions import InvalidArgument, ParameterNotFound
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names, select_parameters
from adaptkin.model.robot import Robot

TILTED = Path(__file__).parents[1] / "data" / "test_tilted_prismatic.urdf"


def random_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    q = pin.neutral(model)
    for joint in model.joints[1:]:
        i = joint.idx_q
        if joint.nq == 1:
            q[i] = rng.uniform(-1.5, 1.5) if "P" not in joint.shortname()[10:12] else 0.1
        else:
            angle = rng.uniform(-np.pi, np.pi)
            q[i : i + 2] = np.cos(angle), np.sin(angle)
    return q


def geometric_models():
    ur5 = Robot.from_urdf(get_robot("ur5").urdf_path)
    tilted = Robot.from_urdf(TILTED)
    base = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([1.0, 0.5, -0.2]))
    for robot, frame in ((ur5, "tool0"), (tilted, "tool")):
        names = preset_names(robot, frame, "full", base=True, marker=True)
        yield GeometricModel(robot, frame, names, base=base, marker=[0.01, -0.02, 0.05])


@pytest.mark.parametrize("geometry", list(geometric_models()), ids=["ur5", "tilted"])
def test_theta_jacobian_equals_finite_differences(geometry):
    rng = np.random.default_rng(3)
    theta = rng.normal(0.0, 0.01, geometry.size)
    lin = geometry.linearize(theta)
    h = 1e-6
    for _ in range(3):
        q = random_q(lin.model, rng)
        m = lin.evaluate(q)
        Y = np.zeros_like(m.Y)
        for k in range(geometry.size):
            step = np.zeros(geometry.size)
            step[k] = h
            xp, Rp = geometry.measure(q, theta + step)
            xm, Rm = geometry.measure(q, theta - step)
            Y[:3, k] = (xp - xm) / (2 * h)
            Y[3:, k] = pin.log3(Rp @ Rm.T) / (2 * h)
        np.testing.assert_allclose(m.Y, Y, atol=1e-7)


@pytest.mark.parametrize("geometry", list(geometric_models()), ids=["ur5", "tilted"])
def test_q_jacobian_of_the_measured_point_equals_finite_differences(geometry):
    rng = np.random.default_rng(4)
    lin = geometry.linearize(rng.normal(0.0, 0.01, geometry.size))
    model, h = lin.model, 1e-6
    q = random_q(model, rng)
    J = np.zeros((6, model.nv))
    for j in range(model.nv):
        dv = np.zeros(model.nv)
        dv[j] = h
        plus, minus = (
            lin.evaluate(pin.integrate(model, q, dv)),
            lin.evaluate(pin.integrate(model, q, -dv)),
        )
        J[:3, j] = (plus.x - minus.x) / (2 * h)
        J[3:, j] = pin.log3(plus.R @ minus.R.T) / (2 * h)
    np.testing.assert_allclose(lin.evaluate(q).J, J, atol=1e-7)


def test_a_joint_offset_is_the_same_as_a_shifted_joint_position():
    robot = Robot.from_urdf(TILTED)
    geometry = GeometricModel(robot, "tool", "*.offset")
    theta = np.array([0.03, -0.02, 0.05, 0.04])  # j1, slide [m], tilted, spin
    shifted = robot.model
    rng = np.random.default_rng(5)
    lin = geometry.linearize(theta)
    for _ in range(20):
        q = random_q(shifted, rng)
        q_plus = pin.integrate(shifted, q, theta)  # nv = 4: one per joint, in chain order
        pose = robot.frame_pose(q_plus, "tool")  # the nominal arm at q + offset
        m = lin.evaluate(q)  # the model with the offsets folded into its origins, at q
        np.testing.assert_allclose(m.x, pose.translation, atol=1e-12)
        np.testing.assert_allclose(m.R, pose.rotation, atol=1e-12)


def test_offsets_of_fixed_joints_and_unknown_names_are_refused_with_the_valid_names():
    robot = Robot.from_urdf(TILTED)
    with pytest.raises(InvalidArgument, match="'mount' is fixed, it has no zero offset"):
        select_parameters(robot, "tool", "mount.offset")
    with pytest.raises(ParameterNotFound, match="slide.offset"):
        select_parameters(robot, "tool", "nope.x")


def test_presets_grow_from_translations_to_offsets_to_full():
    robot = Robot.from_urdf(TILTED)
    sizes = [len(preset_names(robot, "tool", model)) for model in ("translations", "offsets")]
    full = preset_names(robot, "tool", "full", base=True, marker=True)
    assert sizes == [6 * 3, 6 * 3 + 4]  # 6 chain joints (2 fixed), 4 moving joints
    assert len(full) == 6 * 6 + 4 + 6 + 3


def _tiago_urdf() -> Path:
    """example-robot-data's TIAGo (a dependency of adaptkin)."""
    import importlib.metadata

    share = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(str(share)) / "tiago_description" / "robots" / "tiago.urdf"


@pytest.mark.parametrize(
    "urdf, frame",
    [
        (get_robot("ur5").urdf_path, "tool0"),
        (TILTED, "tool"),
        # a mimic finger below a fixed tool joint: changing that origin moves the other finger
        (Path(__file__).parents[1] / "data" / "test_mimic_gripper.urdf", "left_finger"),
        (None, "wrist_ft_tool_link"),  # a tree with fixed joints on and off the chain
    ],
)
def test_robot_at_places_every_joint_and_frame_as_the_rebuilt_urdf_does(urdf, frame):
    """``robot_at`` writes the origins into a copy of the nominal model; Pinocchio's model built
    from the edited URDF text is the reference, every joint and frame placement."""
    robot = Robot.from_urdf(urdf if urdf is not None else _tiago_urdf())
    geometry = GeometricModel(robot, frame, preset_names(robot, frame, "full", True, True))
    rng = np.random.default_rng(3)
    for _ in range(3):
        theta = rng.normal(0.0, 0.05, geometry.size)
        fast = geometry.robot_at(theta).model
        built = pin.buildModelFromXML(geometry.urdf_text(theta), mimic=True)
        assert [f.name for f in fast.frames] == [f.name for f in built.frames]
        pairs = list(zip(fast.jointPlacements, built.jointPlacements, strict=True))
        frames = zip(fast.frames, built.frames, strict=True)
        pairs += [(a.placement, b.placement) for a, b in frames]
        worst = max(float(np.max(np.abs(a.homogeneous - b.homogeneous))) for a, b in pairs)
        assert worst < 1e-12
        # and the origins moved: the nominal model is not what came back
        nominal = robot.model
        moved = max(
            float(np.max(np.abs(a.homogeneous - b.homogeneous)))
            for a, b in zip(fast.jointPlacements, nominal.jointPlacements, strict=True)
        )
        assert moved > 1e-3
