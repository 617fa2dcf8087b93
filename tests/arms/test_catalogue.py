"""Properties of the example-robot-data catalogue."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pinocchio as pin
import pytest
import yourdfpy
from lxml import etree

from adaptkin.arms.catalogue import (
    RobotEntry,
    available_robots,
    get_robot,
    resolve_package_uri,
    robot_names,
)
from adaptkin.exceptions import AdaptkinError, RobotNotFound

EXPECTED_CHAIN_LENGTHS = {
    "double_pendulum": 2,
    "kinova": 6,
    "panda": 7,
    "so101": 5,
    "so_arm100": 5,
    "talos_left_arm": 6,
    "ur10": 6,
    "ur3": 6,
    "ur5": 6,
    "xarm7": 7,
    "z1": 6,
}
MOVING_TYPES = {"revolute", "continuous", "prismatic"}


def mesh_uris(entry: RobotEntry) -> list[str]:
    root = etree.parse(str(entry.urdf_path)).getroot()
    return [mesh.get("filename") for mesh in root.iter("mesh")]


def test_catalogue_holds_the_required_robots_sorted() -> None:
    names = robot_names()
    assert names == sorted(names)
    assert set(EXPECTED_CHAIN_LENGTHS) == set(names)


def test_unknown_robot_lists_valid_names() -> None:
    with pytest.raises(RobotNotFound) as caught:
        get_robot("pandaa")
    assert caught.value.valid == robot_names()
    assert "panda" in str(caught.value) and "ur5" in str(caught.value)
    assert isinstance(caught.value, AdaptkinError)


def test_entries_are_cached_and_frozen() -> None:
    entry = get_robot("panda")
    assert get_robot("panda") is entry
    with pytest.raises(dataclasses.FrozenInstanceError):
        entry.name = "other"  # type: ignore[misc]


def test_available_robots_follow_robot_names() -> None:
    assert [entry.name for entry in available_robots()] == robot_names()


def test_package_dirs_is_the_share_folder_above_robots() -> None:
    entry = get_robot("ur5")
    (share,) = entry.package_dirs
    assert share.name == "share"
    assert (share / "example-robot-data" / "robots").is_dir()
    assert entry.urdf_path.is_relative_to(share)


def test_panda_default_frame_is_panda_hand() -> None:
    assert get_robot("panda").default_frame == "panda_hand"
    assert all(get_robot(name).default_frame == "tool0" for name in ("ur3", "ur5", "ur10"))


@pytest.mark.parametrize("name", robot_names())
def test_every_mesh_uri_resolves_to_an_existing_file(name: str) -> None:
    entry = get_robot(name)
    uris = mesh_uris(entry)
    assert uris, "every catalogue URDF has meshes"
    for uri in uris:
        assert uri.startswith("package://example-robot-data/robots/")
        assert Path(entry.resolve_uri(uri)).is_file(), uri


@pytest.mark.parametrize("name", robot_names())
def test_every_robot_builds_with_pinocchio_visual_meshes_found(name: str) -> None:
    entry = get_robot(name)
    model = pin.buildModelFromUrdf(str(entry.urdf_path))
    visual = pin.buildGeomFromUrdf(
        model,
        str(entry.urdf_path),
        pin.GeometryType.VISUAL,
        package_dirs=[str(d) for d in entry.package_dirs],
    )
    meshes = [
        g.meshPath for g in visual.geometryObjects if g.meshPath.endswith((".stl", ".STL", ".dae"))
    ]
    assert meshes
    assert all(Path(path).is_file() for path in meshes)


@pytest.mark.parametrize("name", robot_names())
def test_end_effector_frames_are_body_frames(name: str) -> None:
    entry = get_robot(name)
    model = pin.buildModelFromUrdf(str(entry.urdf_path))
    assert entry.end_effector_frames
    for frame in entry.end_effector_frames:
        assert model.existFrame(frame, pin.FrameType.BODY), frame


@pytest.mark.parametrize("name", robot_names())
def test_joints_are_the_moving_chain_to_the_default_frame(name: str) -> None:
    entry = get_robot(name)
    model = pin.buildModelFromUrdf(str(entry.urdf_path))
    frame = model.frames[model.getFrameId(entry.default_frame, pin.FrameType.BODY)]
    chain = [model.names[i] for i in model.supports[frame.parentJoint][1:]]
    assert list(entry.joints) == chain
    assert len(entry.joints) == EXPECTED_CHAIN_LENGTHS[name]
    urdf_types = {
        joint.get("name"): joint.get("type")
        for joint in etree.parse(str(entry.urdf_path)).getroot().findall("joint")
    }
    assert all(urdf_types[joint] in MOVING_TYPES for joint in entry.joints)


def test_yourdfpy_loads_meshes_through_resolve_uri() -> None:
    entry = get_robot("double_pendulum")
    root = etree.parse(str(entry.urdf_path)).getroot()
    visual_meshes = [visual.find("geometry/mesh") for visual in root.iter("visual")]
    robot = yourdfpy.URDF.load(entry.urdf_path, filename_handler=entry.resolve_uri)
    assert len(robot.scene.geometry) == len(visual_meshes) == 3


def test_resolve_package_uri_leaves_other_names_unchanged(tmp_path: Path) -> None:
    assert resolve_package_uri("meshes/a.stl", [tmp_path]) == "meshes/a.stl"
    assert resolve_package_uri("package://nope/a.stl", [tmp_path]) == "package://nope/a.stl"
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.stl").write_text("solid a\nendsolid a\n")
    assert resolve_package_uri("package://pkg/a.stl", [tmp_path]) == str(tmp_path / "pkg" / "a.stl")


@pytest.mark.parametrize("name", robot_names())
def test_the_full_model_at_zero_is_the_urdf_on_every_end_effector_frame(name: str) -> None:
    """Every catalogue frame through the full model (base, marker; the frame looked up as the
    robot does, a link before a joint of the same name): at theta = 0 its prediction is the
    URDF's forward kinematics, and its Jacobian that of finite differences."""
    import numpy as np

    from adaptkin.model.geometric_model import GeometricModel
    from adaptkin.model.geometry_parameters import preset_names
    from adaptkin.model.robot import Robot

    entry = get_robot(name)
    robot = Robot.from_urdf(entry.urdf_path)
    rng = np.random.default_rng(0)
    q = robot.configurations(entry.joints, rng.uniform(-1.0, 1.0, (3, len(entry.joints))))
    for frame in entry.end_effector_frames:
        geometry = GeometricModel(robot, frame, preset_names(robot, frame, "full", True, True))
        x, _, Y = geometry.linearize(np.zeros(geometry.size)).evaluate_many(q)
        fid = robot.frame_id(frame)
        np.testing.assert_allclose(x, [robot.frame_position(c, fid) for c in q], atol=1e-12)
        h, k = 1e-7, int(rng.integers(geometry.size))
        step = np.zeros(geometry.size)
        step[k] = h
        x_h, _, _ = geometry.linearize(step).evaluate_many(q)
        np.testing.assert_allclose(Y[:, :3, k], (x_h - x) / h, atol=1e-5)
