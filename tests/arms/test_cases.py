"""Named cases: every case builds with the settings it names; unknown names list the valid ones."""

from __future__ import annotations

import pytest

from adaptkin.arms.cases import CASE_SETTINGS, CASES, GEOMETRIC_CASES, arm_setup, build_case
from adaptkin.arms.setup import ARM_SETTINGS, ARM_STACK_SETTINGS
from adaptkin.exceptions import InvalidArgument


def test_every_arm_case_has_settings_and_builds_with_them() -> None:
    assert set(CASE_SETTINGS) == set(CASES) - {"paper_2link"} - set(GEOMETRIC_CASES)
    named = {"ARM_SETTINGS": ARM_SETTINGS, "ARM_STACK_SETTINGS": ARM_STACK_SETTINGS}
    for name in ("ur5_pose6", "panda_pos3_stack"):
        case = build_case(name, duration=0.1, rate=100.0)
        assert case.experiment.settings == named[CASE_SETTINGS[name]]
        assert f"({CASE_SETTINGS[name]})" in case.description
    robot, frame, axes, _ = CASES["panda_pos3"]
    setup = arm_setup("panda_pos3", duration=0.1, rate=100.0)
    assert (setup.nominal.name, setup.task.frame, ",".join(setup.task.axes)) == (robot, frame, axes)


def test_paper_case_is_the_preset() -> None:
    case = build_case("paper_2link", duration=0.1)
    assert case.experiment.parameters.names == ["joint2.x", "ee_joint.x"]


def test_unknown_cases_list_the_valid_ones() -> None:
    with pytest.raises(InvalidArgument, match="ur5_pose6"):
        build_case("nope")
    with pytest.raises(InvalidArgument, match="panda_pos3"):
        arm_setup("paper_2link")


def test_the_full_model_case_builds_the_geometric_experiment() -> None:
    case = build_case("ur5_full", duration=0.1, rate=100.0)
    assert case.experiment.geometry.size == 54  # 8 chain origins x 6 + 6 offsets
    assert "full model" in case.description
