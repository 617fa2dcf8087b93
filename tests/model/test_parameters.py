"""Parameter selection by name, reading and writing URDF origins through Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_configurations

from adaptkin.calibration.urdf_export import write_calibrated_urdf
from adaptkin.exceptions import AdaptkinError, InvalidArgument, ParameterNotFound
from adaptkin.model.parameters import ParameterSet, all_parameters
from adaptkin.model.robot import Robot


def test_names_follow_urdf_joints_including_fixed_ones(planar):
    names = [p.name for p in all_parameters(planar)]
    assert names == [f"{j}.{a}" for j in ("joint1", "joint2", "ee_joint") for a in "xyz"]


def test_nominal_values_are_the_urdf_origins(planar):
    parameters = ParameterSet(planar, ["joint2.x", "ee_joint.x", "joint2.y"])
    assert parameters.names == ["joint2.x", "joint2.y", "ee_joint.x"]
    np.testing.assert_array_equal(parameters.nominal, [0.6, 0.0, 0.4])


def test_glob_patterns_select_in_model_order(panda):
    parameters = ParameterSet(panda, ["panda_joint[2-3].*", "panda_joint1.z"])
    assert parameters.names == [
        "panda_joint1.z",
        *(f"panda_joint{j}.{a}" for j in (2, 3) for a in "xyz"),
    ]


def test_unknown_pattern_is_an_error_listing_valid_names(planar):
    with pytest.raises(ParameterNotFound) as caught:
        ParameterSet(planar, ["joint9.x"])
    assert "joint9.x" in str(caught.value) and "ee_joint.x" in str(caught.value)
    assert isinstance(caught.value, AdaptkinError)


@pytest.mark.parametrize(
    "pattern, flag",
    [("base.*", "--base"), ("marker.x", "--marker"), ("joint1.rx", "--model offsets|full"),
     ("joint1.offset", "--model offsets|full")],
)  # fmt: skip
def test_a_full_model_name_says_which_model_has_it(planar, pattern, flag):
    """The translation-only model refuses the full model's names and says where they are."""
    with pytest.raises(ParameterNotFound) as caught:
        ParameterSet(planar, [pattern])
    message = str(caught.value)
    assert caught.value.hint and flag in caught.value.hint and flag in message
    assert "full geometric model" in message and "ee_joint.x" in message


def test_an_unknown_translation_name_has_no_hint(planar):
    with pytest.raises(ParameterNotFound) as caught:
        ParameterSet(planar, ["joint9.x"])
    assert caught.value.hint == "" and "full geometric model" not in str(caught.value)


def test_empty_selection_is_an_error(planar):
    with pytest.raises(InvalidArgument):
        ParameterSet(planar, [" "])


def test_apply_returns_a_copy_and_leaves_the_nominal_untouched(planar):
    parameters = ParameterSet(planar, ["*.x"])
    before = parameters.read(planar.model).copy()
    twin = parameters.apply(planar, before + 0.1)
    np.testing.assert_allclose(parameters.read(twin.model), before + 0.1)
    np.testing.assert_array_equal(parameters.read(planar.model), before)


def test_wrong_length_phi_is_an_error_naming_the_parameters(planar):
    parameters = ParameterSet(planar, ["joint2.x", "ee_joint.x"])
    with pytest.raises(InvalidArgument, match="joint2.x, ee_joint.x"):
        parameters.apply(planar, [0.1])


@pytest.mark.parametrize("robot_fixture", ["planar", "panda", "ur5"])
def test_writing_parameters_equals_editing_the_urdf(robot_fixture, request, tmp_path):
    """Pinocchio placements written by ParameterSet match a URDF whose origins were edited."""
    robot: Robot = request.getfixturevalue(robot_fixture)
    parameters = ParameterSet(robot, ["*"])
    rng = np.random.default_rng(0)
    phi = parameters.nominal + rng.normal(0, 0.01, len(parameters))
    twin = parameters.apply(robot, phi)
    edited = write_calibrated_urdf(
        robot.urdf_path, tmp_path / "edited.urdf", parameters.origins(twin.model)
    )
    reloaded = Robot.from_urdf(edited)
    np.testing.assert_allclose(parameters.read(reloaded.model), phi, atol=1e-12)
    for q in random_configurations(robot, 3, seed=1):
        for frame in robot.link_names:
            np.testing.assert_allclose(
                twin.frame_position(q, frame), reloaded.frame_position(q, frame), atol=1e-12
            )


@pytest.mark.parametrize("content", ["not xml at all", "<foo/>", ""])
def test_a_file_that_is_not_urdf_xml_is_a_urdf_error(tmp_path, content, capfd):
    from adaptkin.exceptions import URDFError

    path = tmp_path / "bad.urdf"
    path.write_text(content)
    with pytest.raises(URDFError, match="bad.urdf"):
        Robot.from_urdf(path)
    assert capfd.readouterr().err == ""  # Pinocchio's parser never ran, so printed nothing
