"""The full geometric export: joint origins with rotations, folded zero offsets, a world link.

The reference kinematics here are composed with numpy from the URDF text (read with lxml), the
perturbations and the offsets, independently of the exporter; the exported files are loaded by
Pinocchio and by yourdfpy.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from lxml import etree

import adaptkin.calibration.urdf_splice as urdf_splice
from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.urdf_export import (
    add_world_link,
    fold_joint_offset,
    origin_matrix,
    read_joint_origins,
    write_calibrated_urdf,
)
from adaptkin.exceptions import InvalidArgument, JointNotFound, URDFError

FIXTURE = Path(__file__).parents[1] / "data" / "test_mimic_gripper.urdf"
FIXTURE_JOINTS = ["joint1", "joint2", "joint3", "tool_joint", "finger_joint1", "finger_joint2"]
UR5 = get_robot("ur5").urdf_path

PRISMATIC_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"/>
  <link name="carriage"/>
  <link name="arm"/>
  <link name="tip"/>
  <joint name="slide" type="prismatic">
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.4 0.5"/>
    <parent link="base"/>
    <child link="carriage"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="turn" type="revolute">
    <origin xyz="0 0.05 0.1" rpy="0 0 0"/>
    <parent link="carriage"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <parent link="arm"/>
    <child link="tip"/>
  </joint>
</robot>
"""


# --- independent kinematics -------------------------------------------------------------------


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_rotation(rpy: np.ndarray) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0])


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues, written out."""
    x, y, z = axis / np.linalg.norm(axis)
    c, s, t = np.cos(angle), np.sin(angle), 1.0 - np.cos(angle)
    return np.array(
        [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ]
    )


def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = rotation, translation
    return matrix


def motion(joint: Joint, value: float) -> np.ndarray:
    """Transform joint frame -> child link frame at joint value ``value``."""
    if joint.type in ("revolute", "continuous"):
        return homogeneous(axis_rotation(joint.axis, value), np.zeros(3))
    if joint.type == "prismatic":
        return homogeneous(np.eye(3), value * joint.axis / np.linalg.norm(joint.axis))
    return np.eye(4)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(a.T @ b)))


@dataclass
class Joint:
    name: str
    type: str
    parent: str
    child: str
    axis: np.ndarray
    origin: np.ndarray  # 4x4, as written in the source


def urdf_joints(path: Path) -> dict[str, Joint]:
    """The top-level joints of a URDF, read with lxml (defaults as in the URDF spec)."""
    joints = {}
    for element in etree.parse(str(path)).getroot().findall("joint"):
        origin = element.find("origin")
        attributes = {} if origin is None else origin.attrib
        xyz = np.array([float(v) for v in attributes.get("xyz", "0 0 0").split()])
        rpy = np.array([float(v) for v in attributes.get("rpy", "0 0 0").split()])
        axis = element.find("axis")
        joints[element.get("name")] = Joint(
            name=element.get("name"),
            type=element.get("type"),
            parent=element.find("parent").get("link"),
            child=element.find("child").get("link"),
            axis=np.array(
                [float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()]
            ),
            origin=homogeneous(rpy_rotation(rpy), xyz),
        )
    return joints


def chain(joints: dict[str, Joint], link: str) -> list[Joint]:
    """Joints from the root link down to ``link``."""
    by_child = {joint.child: joint for joint in joints.values()}
    path = []
    while link in by_child:
        path.append(by_child[link])
        link = by_child[link].parent
    return path[::-1]


def compose(
    path: list[Joint], origins: dict[str, np.ndarray], values: dict[str, float]
) -> np.ndarray:
    transform = np.eye(4)
    for joint in path:
        transform = transform @ origins[joint.name] @ motion(joint, values.get(joint.name, 0.0))
    return transform


def pinocchio_q(model: pin.Model, values: dict[str, float]) -> np.ndarray:
    """Pinocchio configuration of joint values by name (continuous joints as cos, sin)."""
    q = pin.neutral(model)
    for joint_id in range(1, model.njoints):
        name, joint = model.names[joint_id], model.joints[joint_id]
        value = values.get(name, 0.0)
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q[joint.idx_q] = value
    return q


def load_yourdfpy(path: Path) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(
        path,
        load_meshes=False,
        build_scene_graph=True,
        filename_handler=yourdfpy.filename_handler_null,
    )


def masked(text: str, joints: list[str]) -> str:
    """``text`` with the xyz and rpy attributes of the named joints' ``<origin>`` removed."""
    for name in joints:
        span = re.search(r"<joint\s+name=([\"'])" + re.escape(name) + r"\1.*?</joint>", text, re.S)
        assert span is not None, name
        block = re.sub(
            r"<origin\b[^>]*>",
            lambda tag: re.sub(r"\s(?:xyz|rpy)\s*=\s*(\"[^\"]*\"|'[^']*')", "", tag.group()),
            span.group(),
        )
        text = text[: span.start()] + block + text[span.end() :]
    return text


# --- THE test ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("urdf", "frames"),
    [(UR5, ["tool0"]), (FIXTURE, ["tool", "left_finger"])],
    ids=["ur5", "mimic_gripper"],
)
def test_perturbed_origins_and_folded_offsets_reload_in_pinocchio_and_yourdfpy(
    tmp_path: Path, urdf: Path, frames: list[str]
) -> None:
    rng = np.random.default_rng(20240611)
    joints = urdf_joints(urdf)
    paths = {frame: chain(joints, frame) for frame in frames}
    on_chain = list(dict.fromkeys(joint.name for path in paths.values() for joint in path))
    perturbed, offsets, exported_origins = {}, {}, {}
    for name in on_chain:
        joint = joints[name]
        origin = joint.origin @ homogeneous(pin.exp3(rng.normal(0.0, 0.005, 3)), np.zeros(3))
        origin[:3, 3] += rng.normal(0.0, 0.005, 3)
        perturbed[name] = origin
        if joint.type in ("revolute", "continuous"):
            offsets[name] = rng.normal(0.0, 0.01)
            origin = fold_joint_offset(origin, joint.type, joint.axis, offsets[name])
        exported_origins[name] = origin
    assert len(offsets) == (6 if urdf == UR5 else 3)
    path = write_calibrated_urdf(urdf, tmp_path / "calibrated.urdf", exported_origins)

    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    robot = load_yourdfpy(path)
    frame_ids = {frame: model.getFrameId(frame) for frame in frames}
    moving = [j.name for j in joints.values() if j.type in ("revolute", "continuous", "prismatic")]
    worst_position = worst_angle = 0.0
    for _ in range(1000):
        values = {
            name: rng.uniform(-0.04, 0.04)
            if joints[name].type == "prismatic"
            else rng.uniform(-np.pi, np.pi)
            for name in moving
        }
        true_values = {name: value + offsets.get(name, 0.0) for name, value in values.items()}
        pin.framesForwardKinematics(model, data, pinocchio_q(model, values))
        robot.update_cfg({name: values[name] for name in robot.actuated_joint_names})
        for frame, chain_path in paths.items():
            expected = compose(chain_path, perturbed, true_values)
            placement = data.oMf[frame_ids[frame]]
            from_yourdfpy = robot.get_transform(frame, robot.base_link)
            for rotation, translation in (
                (placement.rotation, placement.translation),
                (from_yourdfpy[:3, :3], from_yourdfpy[:3, 3]),
            ):
                position_error = float(np.linalg.norm(translation - expected[:3, 3]))
                worst_position = max(worst_position, position_error)
                worst_angle = max(worst_angle, rotation_angle(expected[:3, :3], rotation))
    assert worst_position < 1e-9
    assert worst_angle < 1e-9

    # Not vacuous: the nominal file is millimetres away from the reference.
    nominal = {name: joint.origin for name, joint in joints.items()}
    frame, chain_path = next(iter(paths.items()))
    shift = (
        compose(chain_path, nominal, values)[:3, 3]
        - compose(chain_path, perturbed, true_values)[:3, 3]
    )
    assert np.linalg.norm(shift) > 1e-3

    # Every byte outside the origin attributes of the exported joints is kept.
    source_text, exported_text = urdf.read_text(), path.read_text()
    kept_source, kept_exported = masked(source_text, on_chain), masked(exported_text, on_chain)
    if urdf == FIXTURE:  # joint3 has no <origin>: the exporter inserts one
        kept_exported = re.sub(
            r'(<joint name="joint3" type="continuous">)\n\s*<origin\s*/>', r"\1", kept_exported
        )
    assert kept_exported == kept_source


# --- full origins --------------------------------------------------------------------------------


def random_rigid(rng: np.random.Generator) -> np.ndarray:
    return homogeneous(pin.exp3(rng.normal(0.0, 2.0, 3)), rng.normal(0.0, 0.3, 3))


def test_matrix_origins_read_back_as_the_same_transform(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    origins = {name: random_rigid(rng) for name in FIXTURE_JOINTS}
    read = read_joint_origins(write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", origins))
    for name, matrix in origins.items():
        xyz, rpy = read[name]
        np.testing.assert_array_equal(xyz, matrix[:3, 3])  # repr precision: exact floats
        np.testing.assert_allclose(rpy_rotation(rpy), matrix[:3, :3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(origin_matrix(xyz, rpy), matrix, rtol=0, atol=1e-15)


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2, 1.57079632679, np.pi / 2 - 1e-9, 0.0])
def test_rpy_of_a_matrix_rebuilds_it_at_and_near_gimbal_lock(tmp_path: Path, pitch: float) -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        rotation = rpy_rotation(
            np.array([rng.uniform(-np.pi, np.pi), pitch, rng.uniform(-np.pi, np.pi)])
        )
        matrix = homogeneous(rotation, np.zeros(3))
        path = write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", {"joint1": pin.SE3(matrix)})
        _, rpy = read_joint_origins(path)["joint1"]
        np.testing.assert_allclose(rpy_rotation(rpy), rotation, rtol=0, atol=2e-15)


def test_xyz_rpy_pair_is_written_as_given(tmp_path: Path) -> None:
    origins = {
        "joint1": ((0.1, 0.2, 0.3), (0.1 + 0.2, -0.0, 1e-300)),
        "joint3": ([1, 2, 3], [4, 5, 6]),
    }
    read = read_joint_origins(write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", origins))
    for name, (xyz, rpy) in origins.items():
        np.testing.assert_array_equal(read[name][0], xyz)
        np.testing.assert_array_equal(read[name][1], rpy)
    assert np.signbit(read["joint1"][1][1])


def test_full_origin_adds_missing_attributes_and_elements_only(tmp_path: Path) -> None:
    matrix = homogeneous(rot_z(0.3) @ rot_x(0.2), np.array([0.01, 0.02, 0.03]))
    origins = {"joint2": matrix, "joint3": matrix, "tool_joint": matrix}
    path = write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", origins)
    root = etree.parse(str(path)).getroot()
    joint2 = root.find("joint[@name='joint2']/origin")
    assert set(joint2.attrib) == {"xyz", "rpy"}
    assert len(root.findall("joint[@name='joint3']/origin")) == 1
    source_lines = FIXTURE.read_bytes().splitlines(keepends=True)
    exported_lines = path.read_bytes().splitlines(keepends=True)
    inserted = [line for line in exported_lines if line not in source_lines]
    removed = [line for line in source_lines if line not in exported_lines]
    assert len(inserted) == 3 and all(
        b"<origin xyz=" in line and b" rpy=" in line for line in inserted
    )
    assert len(removed) == 2 and all(b"<origin " in line for line in removed)
    assert b"<origin xyz='" in path.read_bytes()  # joint2's single quotes are kept
    np.testing.assert_array_equal(read_joint_origins(path)["joint1"][1], [0.0, 0.0, 0.0])


def test_xyz_only_keeps_the_source_rpy_text(tmp_path: Path) -> None:
    path = write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", {"tool_joint": (0.0, 0.0, 0.3)})
    assert b'<origin xyz="0.0 0.0 0.3" rpy="0 0 -0.7853981633974483"/>' in path.read_bytes()


def test_origins_of_pinocchio_se3_and_4x4_agree(tmp_path: Path) -> None:
    placement = pin.SE3.Random()
    one = write_calibrated_urdf(FIXTURE, tmp_path / "a.urdf", {"joint1": placement})
    two = write_calibrated_urdf(FIXTURE, tmp_path / "b.urdf", {"joint1": placement.homogeneous})
    assert one.read_bytes() == two.read_bytes()


def bad(matrix: np.ndarray, row: int, column: int, value: float) -> np.ndarray:
    matrix = matrix.copy()
    matrix[row, column] = value
    return matrix


RIGID = homogeneous(rot_z(0.4) @ rot_y(0.3), np.array([0.1, 0.2, 0.3]))


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        (np.diag([1.0, 1.0, 1.001, 1.0]), "not orthonormal"),
        (RIGID @ np.diag([1.0, 1.0, 1.0 + 2e-9, 1.0]), "not orthonormal"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "determinant"),
        (bad(RIGID, 3, 0, 1e-6), "last row"),
        (bad(RIGID, 3, 3, 2.0), "last row"),
        (bad(RIGID, 0, 3, np.nan), "non-finite"),
        (bad(RIGID, 1, 1, np.inf), "non-finite"),
        (RIGID[:3], "shape (3, 4)"),
        (((0.0, 0.0, 0.0), (0.0, np.nan, 0.0)), "finite"),
        (((0.0, 0.0), (0.0, 0.0)), "shape (2, 2)"),
        ("abc", "expected xyz"),
    ],
)
def test_bad_origin_raises_invalid_argument_naming_joint_and_defect(
    tmp_path: Path, value: object, problem: str
) -> None:
    with pytest.raises(InvalidArgument) as caught:
        write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", {"joint2": value})
    assert caught.value.argument.startswith("origins['joint2']")
    assert problem in str(caught.value)
    assert not (tmp_path / "out.urdf").exists()


def test_nearly_rigid_matrix_within_tolerance_is_accepted(tmp_path: Path) -> None:
    matrix = RIGID @ np.diag([1.0, 1.0, 1.0 + 4e-10, 1.0])
    matrix[3, :3] = 1e-12
    write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", {"joint2": matrix})


def test_unknown_joint_with_matrix_lists_valid_names(tmp_path: Path) -> None:
    with pytest.raises(JointNotFound) as caught:
        write_calibrated_urdf(FIXTURE, tmp_path / "out.urdf", {"joint9": RIGID})
    assert caught.value.valid == FIXTURE_JOINTS


def test_origin_matrix_follows_the_urdf_convention() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        xyz, rpy = rng.normal(size=3), rng.uniform(-np.pi, np.pi, 3)
        np.testing.assert_allclose(
            origin_matrix(xyz, rpy), homogeneous(rpy_rotation(rpy), xyz), rtol=0, atol=1e-15
        )
    with pytest.raises(InvalidArgument):
        origin_matrix((0.0, 0.0), (0.0, 0.0, 0.0))


# --- fold_joint_offset ---------------------------------------------------------------------------


def fk_equal_after_fold(tmp_path: Path, urdf: Path, frame: str, offsets: dict[str, float]) -> None:
    """Pinocchio FK of the folded export at q equals the original at q + offsets."""
    joints = urdf_joints(urdf)
    folded = {
        name: fold_joint_offset(joints[name].origin, joints[name].type, joints[name].axis, offset)
        for name, offset in offsets.items()
    }
    original = pin.buildModelFromUrdf(str(urdf))
    exported = pin.buildModelFromUrdf(str(write_calibrated_urdf(urdf, tmp_path / "f.urdf", folded)))
    data_original, data_exported = original.createData(), exported.createData()
    frame_id = original.getFrameId(frame)
    assert exported.getFrameId(frame) == frame_id
    rng = np.random.default_rng(4)
    for _ in range(200):
        values = {name: rng.uniform(-1.0, 1.0) for name in original.names[1:]}
        shifted = {name: value + offsets.get(name, 0.0) for name, value in values.items()}
        pin.framesForwardKinematics(original, data_original, pinocchio_q(original, shifted))
        pin.framesForwardKinematics(exported, data_exported, pinocchio_q(exported, values))
        expected, actual = data_original.oMf[frame_id], data_exported.oMf[frame_id]
        np.testing.assert_allclose(actual.translation, expected.translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(actual.rotation, expected.rotation, rtol=0, atol=1e-12)
    pin.framesForwardKinematics(original, data_original, pinocchio_q(original, values))
    shift = data_original.oMf[frame_id].translation - data_exported.oMf[frame_id].translation
    assert np.linalg.norm(shift) > 1e-3  # the offsets are seen: the test is not vacuous


def test_folded_revolute_offsets_match_pinocchio_at_shifted_q_ur5(tmp_path: Path) -> None:
    revolute = [j.name for j in urdf_joints(UR5).values() if j.type == "revolute"]
    assert len(revolute) == 6
    rng = np.random.default_rng(5)
    fk_equal_after_fold(tmp_path, UR5, "tool0", {name: rng.normal(0.0, 0.05) for name in revolute})


def test_folded_prismatic_offset_matches_pinocchio_at_shifted_q(tmp_path: Path) -> None:
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(PRISMATIC_URDF)
    fk_equal_after_fold(tmp_path, urdf, "tip", {"slide": 0.037})
    fk_equal_after_fold(tmp_path, urdf, "tip", {"slide": -0.02, "turn": 0.3})


def test_fold_algebra_and_zero_offset() -> None:
    rng = np.random.default_rng(6)
    origin, axis = random_rigid(rng), rng.normal(size=3)
    np.testing.assert_array_equal(fold_joint_offset(origin, "revolute", axis, 0.0), origin)
    for joint_type in ("revolute", "continuous", "prismatic"):
        joint = Joint("j", joint_type, "a", "b", axis, origin)
        folded = fold_joint_offset(origin, joint_type, axis, 0.25)
        for q in rng.uniform(-3.0, 3.0, 10):
            np.testing.assert_allclose(
                folded @ motion(joint, q), origin @ motion(joint, q + 0.25), rtol=0, atol=1e-14
            )


@pytest.mark.parametrize(
    ("arguments", "argument"),
    [
        ((np.eye(4), "fixed", (0, 0, 1), 0.1), "joint_type"),
        ((np.eye(4), "floating", (0, 0, 1), 0.1), "joint_type"),
        ((np.eye(4), "revolute", (0, 0, 0), 0.1), "axis"),
        ((np.eye(4), "revolute", (0, 1), 0.1), "axis"),
        ((np.eye(4), "revolute", (0, 0, 1), np.nan), "offset"),
        ((np.eye(4), "revolute", (0, 0, 1), "x"), "offset"),
        ((np.diag([1.0, 1.0, -1.0, 1.0]), "revolute", (0, 0, 1), 0.1), "origin"),
    ],
)
def test_fold_rejects_bad_input(arguments: tuple, argument: str) -> None:
    with pytest.raises(InvalidArgument) as caught:
        fold_joint_offset(*arguments)
    assert caught.value.argument == argument


# --- world link ----------------------------------------------------------------------------------

BASE_XYZ, BASE_RPY = (1.25, -0.5, 0.75), (0.1, -0.2, 2.5)


def without_world_block(text: str, world: str, root: str) -> str:
    """``text`` with the inserted world link and joint removed (and the line breaks before them)."""
    pattern = (
        rf'\r?\n[ \t]*<link name="{world}"/>\r?\n[ \t]*<joint name="{world}_to_{root}" '
        r'type="fixed">.*?</joint>'
    )
    removed, count = re.subn(pattern, "", text, count=1, flags=re.S)
    assert count == 1
    return removed


def test_world_link_already_a_link_raises(tmp_path: Path) -> None:
    with pytest.raises(InvalidArgument) as caught:
        add_world_link(UR5, tmp_path / "out.urdf", "world", BASE_XYZ, BASE_RPY)  # UR5's own root
    assert caught.value.argument == "world_link" and "'world' is already a link" in str(
        caught.value
    )
    with pytest.raises(InvalidArgument):
        add_world_link(UR5, tmp_path / "out.urdf", "wrist_3_link", BASE_XYZ, BASE_RPY)
    assert not (tmp_path / "out.urdf").exists()


def test_world_link_becomes_the_root_with_the_base_pose(tmp_path: Path) -> None:
    path = add_world_link(UR5, tmp_path / "out.urdf", "tracker", BASE_XYZ, BASE_RPY)
    text = path.read_text()
    assert without_world_block(text, "tracker", "world") == UR5.read_text()
    base = homogeneous(rpy_rotation(np.array(BASE_RPY)), np.array(BASE_XYZ))
    root = etree.parse(str(path)).getroot()
    joint = root.find("joint[@name='tracker_to_world']")
    assert joint.get("type") == "fixed"
    assert (
        joint.find("parent").get("link") == "tracker" and joint.find("child").get("link") == "world"
    )
    np.testing.assert_array_equal(read_joint_origins(path)["tracker_to_world"][0], BASE_XYZ)
    np.testing.assert_array_equal(read_joint_origins(path)["tracker_to_world"][1], BASE_RPY)

    original, moved = pin.buildModelFromUrdf(str(UR5)), pin.buildModelFromUrdf(str(path))
    data_original, data_moved = original.createData(), moved.createData()
    robot = load_yourdfpy(path)
    assert robot.base_link == "tracker"
    for _ in range(20):
        q = pin.randomConfiguration(original)
        pin.framesForwardKinematics(original, data_original, q)
        pin.framesForwardKinematics(moved, data_moved, q)
        expected = base @ data_original.oMf[original.getFrameId("tool0")].homogeneous
        np.testing.assert_allclose(
            data_moved.oMf[moved.getFrameId("tool0")].homogeneous, expected, rtol=0, atol=1e-12
        )
        robot.update_cfg(dict(zip(robot.actuated_joint_names, q, strict=True)))
        np.testing.assert_allclose(
            robot.get_transform("tool0", "tracker"), expected, rtol=0, atol=1e-12
        )


def test_world_link_with_calibrated_origins_in_one_write(tmp_path: Path) -> None:
    origins = {"joint1": RIGID, "joint3": (0.0, 0.0, 0.1)}
    both = write_calibrated_urdf(
        FIXTURE,
        tmp_path / "both.urdf",
        origins,
        world_link="tracker",
        base_xyz=BASE_XYZ,
        base_rpy=BASE_RPY,
    )
    two_steps = add_world_link(
        write_calibrated_urdf(FIXTURE, tmp_path / "step.urdf", origins),
        tmp_path / "step.urdf",
        "tracker",
        BASE_XYZ,
        BASE_RPY,
    )
    assert both.read_bytes() == two_steps.read_bytes()
    exported = without_world_block(both.read_text(), "tracker", "base_link")
    assert exported == write_calibrated_urdf(FIXTURE, tmp_path / "only.urdf", origins).read_text()
    robot = load_yourdfpy(both)
    assert robot.base_link == "tracker"
    assert robot.joint_map["finger_joint2"].mimic.joint == "finger_joint1"


def test_world_link_keeps_crlf_line_endings(tmp_path: Path) -> None:
    source = get_robot("double_pendulum").urdf_path
    data = add_world_link(source, tmp_path / "out.urdf", "tracker", BASE_XYZ, BASE_RPY).read_bytes()
    assert data.count(b"\r\n") == data.count(b"\n")
    assert b'<link name="tracker"/>' in data
    assert data.count(b"\n") == source.read_bytes().count(b"\n") + 6


def test_world_link_argument_errors(tmp_path: Path) -> None:
    out = tmp_path / "out.urdf"
    with pytest.raises(InvalidArgument, match="base_xyz and base_rpy"):
        write_calibrated_urdf(FIXTURE, out, {}, world_link="tracker")
    with pytest.raises(InvalidArgument, match="need a world_link"):
        write_calibrated_urdf(FIXTURE, out, {}, base_xyz=BASE_XYZ, base_rpy=BASE_RPY)
    with pytest.raises(InvalidArgument, match="non-empty"):
        add_world_link(FIXTURE, out, "", BASE_XYZ, BASE_RPY)
    with pytest.raises(InvalidArgument) as caught:
        add_world_link(FIXTURE, out, "tracker", (0.0, np.inf, 0.0), BASE_RPY)
    assert caught.value.argument == "base_xyz"
    with pytest.raises(InvalidArgument) as caught:
        add_world_link(FIXTURE, out, "tracker", BASE_XYZ, (0.0, 0.0))
    assert caught.value.argument == "base_rpy"
    taken = tmp_path / "taken.urdf"
    taken.write_text(
        FIXTURE.read_text().replace('name="tool_joint"', 'name="tracker_to_base_link"')
    )
    with pytest.raises(InvalidArgument, match="already exists"):
        add_world_link(taken, out, "tracker", BASE_XYZ, BASE_RPY)
    two_roots = tmp_path / "two_roots.urdf"
    two_roots.write_text(
        FIXTURE.read_text().replace(
            '<link name="tool"/>', '<link name="tool"/><link name="loose"/>'
        )
    )
    with pytest.raises(URDFError, match="one root link"):
        add_world_link(two_roots, out, "tracker", BASE_XYZ, BASE_RPY)
    assert not out.exists()


def test_world_link_name_is_escaped(tmp_path: Path) -> None:
    path = add_world_link(FIXTURE, tmp_path / "out.urdf", 'a"<&b', BASE_XYZ, BASE_RPY)
    root = etree.parse(str(path)).getroot()
    assert root.find("link").get("name") == 'a"<&b'
    assert root.find("joint").get("name") == 'a"<&b_to_base_link'
    escaped = re.escape("a&quot;&lt;&amp;b")
    assert without_world_block(path.read_text(), escaped, "base_link") == FIXTURE.read_text()


def test_world_link_fallback_serialisation_is_the_same_document(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    origins = {"joint2": RIGID, "joint3": RIGID}
    arguments = {"world_link": "tracker", "base_xyz": BASE_XYZ, "base_rpy": BASE_RPY}
    spliced = write_calibrated_urdf(FIXTURE, tmp_path / "spliced.urdf", origins, **arguments)
    monkeypatch.setattr(urdf_splice, "splice", lambda *args: None)
    fallback = write_calibrated_urdf(FIXTURE, tmp_path / "fallback.urdf", origins, **arguments)
    assert fallback.read_bytes() != spliced.read_bytes()
    assert etree.tostring(etree.parse(str(fallback)), method="c14n") == etree.tostring(
        etree.parse(str(spliced)), method="c14n"
    )
