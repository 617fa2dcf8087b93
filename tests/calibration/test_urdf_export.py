"""Properties of the calibrated-URDF export."""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from lxml import etree

import adaptkin.calibration.urdf_splice as urdf_splice
from adaptkin.arms.catalogue import get_robot, robot_names
from adaptkin.calibration.urdf_export import read_joint_origins, write_calibrated_urdf
from adaptkin.exceptions import InvalidArgument, JointNotFound, URDFError

FIXTURE = Path(__file__).parents[1] / "data" / "test_mimic_gripper.urdf"
FIXTURE_JOINTS = ["joint1", "joint2", "joint3", "tool_joint", "finger_joint1", "finger_joint2"]
# joint1 has a full origin, joint2 an origin without xyz, joint3 none; tool_joint is fixed.
NEW_ORIGINS = {
    "joint1": (0.0012, -0.0007, 0.3331),
    "joint2": (0.1 + 0.2, 1e-17, -0.0),
    "joint3": (0.01, 0.02, 0.25),
    "tool_joint": (0.001, 0.0, 0.2003),
}


def package_dirs() -> list[str]:
    return [str(d) for d in get_robot("panda").package_dirs]


def export(tmp_path: Path, origins: Mapping = NEW_ORIGINS, source: Path = FIXTURE) -> Path:
    return write_calibrated_urdf(source, tmp_path / "calibrated.urdf", origins)


def parsed(path: Path) -> etree._ElementTree:
    return etree.parse(str(path))


def strip_patched(
    tree: etree._ElementTree, joints: set[str], inserted: set[str]
) -> etree._ElementTree:
    """Remove from ``tree`` what the export may change: xyz of, or whole, patched origins."""
    for joint in tree.getroot().findall("joint"):
        origin = joint.find("origin")
        if joint.get("name") not in joints or origin is None:
            continue
        if joint.get("name") in inserted:
            joint.text = origin.tail
            joint.remove(origin)
        else:
            origin.attrib.pop("xyz", None)
    return tree


def canonical(tree: etree._ElementTree) -> bytes:
    """C14N of the whole document, comments before and after the root included."""
    return etree.tostring(tree, method="c14n")


def test_exported_xyz_reads_back_exactly(tmp_path: Path) -> None:
    origins = read_joint_origins(export(tmp_path))
    for name, xyz in NEW_ORIGINS.items():
        np.testing.assert_array_equal(origins[name][0], np.array(xyz))
    assert np.signbit(origins["joint2"][0][2])


def test_export_keeps_rpy_and_unpatched_origins(tmp_path: Path) -> None:
    before = read_joint_origins(FIXTURE)
    after = read_joint_origins(export(tmp_path))
    assert list(after) == FIXTURE_JOINTS
    for name in FIXTURE_JOINTS:
        np.testing.assert_array_equal(after[name][1], before[name][1])
        if name not in NEW_ORIGINS:
            np.testing.assert_array_equal(after[name][0], before[name][0])


def test_missing_origin_is_inserted_with_zero_rpy(tmp_path: Path) -> None:
    root = etree.parse(str(export(tmp_path))).getroot()
    origin = root.find("joint[@name='joint3']/origin")
    assert origin is not None
    assert origin.get("rpy") == "0 0 0"
    assert root.find("joint[@name='joint2']/origin").get("rpy") == "-1.5707963267948966 0 0"


def test_export_keeps_every_other_element(tmp_path: Path) -> None:
    exported = parsed(export(tmp_path))
    source = parsed(FIXTURE)
    patched = set(NEW_ORIGINS)
    assert canonical(strip_patched(exported, patched, {"joint3"})) == canonical(
        strip_patched(source, patched, set())
    )


def test_export_changes_only_the_patched_origin_lines(tmp_path: Path) -> None:
    source_lines = FIXTURE.read_bytes().splitlines(keepends=True)
    exported_lines = export(tmp_path).read_bytes().splitlines(keepends=True)
    inserted = [line for line in exported_lines if line not in source_lines]
    removed = [line for line in source_lines if line not in exported_lines]
    assert len(inserted) == 4 and all(b"<origin xyz=" in line for line in inserted)
    assert len(removed) == 3 and all(b"<origin " in line for line in removed)
    assert len(exported_lines) == len(source_lines) + 1


def test_export_without_changes_is_byte_identical(tmp_path: Path) -> None:
    assert export(tmp_path, {}).read_bytes() == FIXTURE.read_bytes()


def test_export_keeps_mimic_transmission_gazebo_and_joint_extras(tmp_path: Path) -> None:
    root = etree.parse(str(export(tmp_path))).getroot()
    mimic = root.find("joint[@name='finger_joint2']/mimic")
    assert dict(mimic.attrib) == {"joint": "finger_joint1", "multiplier": "1", "offset": "0"}
    assert root.find("transmission/joint").get("name") == "joint1"
    assert len(root.findall("gazebo")) == 2
    for tag in ("calibration", "dynamics", "safety_controller", "limit"):
        assert root.find(f"joint[@name='joint1']/{tag}") is not None, tag
    robot = yourdfpy.URDF.load(
        tmp_path / "calibrated.urdf",
        load_meshes=False,
        filename_handler=yourdfpy.filename_handler_null,
    )
    assert robot.joint_map["finger_joint2"].mimic.joint == "finger_joint1"


def test_export_keeps_package_uris_and_meshes_load(tmp_path: Path) -> None:
    path = export(tmp_path)
    uris = [mesh.get("filename") for mesh in etree.parse(str(path)).getroot().iter("mesh")]
    source_uris = [
        mesh.get("filename") for mesh in etree.parse(str(FIXTURE)).getroot().iter("mesh")
    ]
    assert uris == source_uris
    assert all(uri.startswith("package://example-robot-data/robots/") for uri in uris)
    _, _, visual = pin.buildModelsFromUrdf(str(path), package_dirs())
    assert visual.ngeoms == 6


def test_export_keeps_comments(tmp_path: Path) -> None:
    def comments(path: Path) -> list[str]:
        root = parsed(path).getroot()
        before_root = reversed(list(root.itersiblings(etree.Comment, preceding=True)))
        return [c.text for c in [*before_root, *root.iter(etree.Comment)]]

    assert comments(export(tmp_path)) == comments(FIXTURE)
    assert len(comments(FIXTURE)) == 3


def edited_in_place(model: pin.Model, origins: Mapping) -> pin.Model:
    """A copy of ``model`` whose joint placements take the new translations."""
    edited = model.copy()
    for name, xyz in origins.items():
        edited.jointPlacements[edited.getJointId(name)].translation = np.array(xyz)
    return edited


@pytest.mark.parametrize(
    ("urdf", "frame"),
    [(FIXTURE, "tool"), (get_robot("panda").urdf_path, "panda_hand")],
    ids=["fixture", "panda"],
)
def test_exported_kinematics_equal_placements_edited_in_pinocchio(
    tmp_path: Path, urdf: Path, frame: str
) -> None:
    nominal = pin.buildModelFromUrdf(str(urdf))
    # Joints whose parent link is the body of the previous joint: the URDF origin is then the
    # Pinocchio joint placement.
    rng = np.random.default_rng(7)
    moving = [nominal.names[i] for i in range(1, 4)]
    current = read_joint_origins(urdf)
    origins = {name: current[name][0] + rng.normal(0.0, 0.01, 3) for name in moving}
    expected = edited_in_place(nominal, origins)
    exported = pin.buildModelFromUrdf(str(export(tmp_path, origins, urdf)))
    data_expected, data_exported = expected.createData(), exported.createData()
    frame_id = exported.getFrameId(frame, pin.FrameType.BODY)
    for _ in range(5):
        q = pin.randomConfiguration(nominal, -np.ones(nominal.nq), np.ones(nominal.nq))
        pin.framesForwardKinematics(expected, data_expected, q)
        pin.framesForwardKinematics(exported, data_exported, q)
        np.testing.assert_allclose(
            data_exported.oMf[frame_id].translation,
            data_expected.oMf[frame_id].translation,
            atol=1e-9,
            rtol=0,
        )
        np.testing.assert_allclose(
            data_exported.oMf[frame_id].rotation, data_expected.oMf[frame_id].rotation, atol=1e-12
        )
    data_nominal = nominal.createData()
    pin.framesForwardKinematics(nominal, data_nominal, q)
    shift = data_nominal.oMf[frame_id].translation - data_exported.oMf[frame_id].translation
    assert np.linalg.norm(shift) > 1e-3  # the edit is seen: the test is not vacuous


@pytest.mark.parametrize("name", robot_names())
def test_catalogue_urdfs_change_only_origin_lines(tmp_path: Path, name: str) -> None:
    source = get_robot(name).urdf_path
    current = read_joint_origins(source)
    origins = {joint: xyz + 1e-4 for joint, (xyz, _) in current.items()}
    path = export(tmp_path, origins, source)
    source_lines = source.read_bytes().splitlines(keepends=True)
    exported_lines = path.read_bytes().splitlines(keepends=True)
    assert len(exported_lines) == len(source_lines)  # every joint of these files has an origin
    changed = [(a, b) for a, b in zip(source_lines, exported_lines, strict=True) if a != b]
    assert len(changed) == len(current)
    assert all(b"xyz=" in a and b"xyz=" in b for a, b in changed)
    read_back = read_joint_origins(path)
    for joint, xyz in origins.items():
        np.testing.assert_array_equal(read_back[joint][0], xyz)


def test_crlf_line_endings_are_kept(tmp_path: Path) -> None:
    source = get_robot("double_pendulum").urdf_path
    assert b"\r\n" in source.read_bytes()
    data = export(tmp_path, {"joint2": (0.0, 0.1, 0.0)}, source).read_bytes()
    assert data.count(b"\r\n") == data.count(b"\n")


def test_fallback_serialisation_keeps_every_other_element(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(urdf_splice, "splice", lambda *args: None)
    path = export(tmp_path)
    assert path.read_bytes() != FIXTURE.read_bytes()  # lxml formatting, not the splice
    patched = set(NEW_ORIGINS)
    exported = strip_patched(parsed(path), patched, {"joint3"})
    source = strip_patched(parsed(FIXTURE), patched, set())
    assert canonical(exported) == canonical(source)


def test_export_in_place_overwrites_source(tmp_path: Path) -> None:
    copy = Path(shutil.copy(FIXTURE, tmp_path / "robot.urdf"))
    assert write_calibrated_urdf(copy, copy, {"joint1": (1.0, 2.0, 3.0)}) == copy
    np.testing.assert_array_equal(read_joint_origins(copy)["joint1"][0], [1.0, 2.0, 3.0])


def test_unknown_joint_lists_valid_names(tmp_path: Path) -> None:
    with pytest.raises(JointNotFound) as caught:
        export(tmp_path, {"joint9": (0.0, 0.0, 0.0)})
    assert caught.value.valid == FIXTURE_JOINTS
    assert "joint9" in str(caught.value) and "finger_joint2" in str(caught.value)
    assert not (tmp_path / "calibrated.urdf").exists()


def test_commented_out_joint_is_not_a_joint(tmp_path: Path) -> None:
    assert "ghost" in FIXTURE.read_text()
    with pytest.raises(JointNotFound):
        export(tmp_path, {"ghost": (0.0, 0.0, 0.0)})


@pytest.mark.parametrize(
    "xyz",
    [(1.0, 2.0), (1.0, 2.0, 3.0, 4.0), [[1.0, 2.0, 3.0]], "abc", (float("nan"), 0.0, 0.0), None],
)
def test_bad_xyz_raises_invalid_argument(tmp_path: Path, xyz: object) -> None:
    with pytest.raises(InvalidArgument) as caught:
        export(tmp_path, {"joint1": xyz})
    assert caught.value.argument == "origins['joint1']"


def test_non_mapping_origins_raise_invalid_argument(tmp_path: Path) -> None:
    with pytest.raises(InvalidArgument):
        export(tmp_path, [("joint1", (0.0, 0.0, 0.0))])  # type: ignore[arg-type]


def test_unreadable_or_malformed_source_raises_urdf_error(tmp_path: Path) -> None:
    with pytest.raises(URDFError):
        export(tmp_path, {}, tmp_path / "missing.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><joint></robot>")
    with pytest.raises(URDFError):
        read_joint_origins(broken)
    not_robot = tmp_path / "sdf.xml"
    not_robot.write_text("<sdf/>")
    with pytest.raises(URDFError):
        read_joint_origins(not_robot)


def test_unwritable_destination_raises_urdf_error(tmp_path: Path) -> None:
    with pytest.raises(URDFError):
        write_calibrated_urdf(FIXTURE, tmp_path / "no" / "such" / "dir.urdf", {})


def test_read_joint_origins_defaults_missing_values_to_zero() -> None:
    origins = read_joint_origins(FIXTURE)
    np.testing.assert_array_equal(origins["joint3"][0], np.zeros(3))
    np.testing.assert_array_equal(origins["joint3"][1], np.zeros(3))
    np.testing.assert_array_equal(origins["joint2"][0], np.zeros(3))
    np.testing.assert_array_equal(origins["joint1"][0], [0.0, 0.0, 0.333])
