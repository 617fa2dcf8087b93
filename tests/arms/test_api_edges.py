"""The Python API's first-hour edges: loading by name, selections as strings, true values named
apart, one export reachable from a run, and the same identifiability rule at both levels."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from adaptkin import ControllerSettings, Experiment, ParameterSet, Robot
from adaptkin.arms.setup import ARM_SETTINGS, ARM_STACK_SETTINGS, arm_experiment
from adaptkin.exceptions import NotIdentifiable, RobotNotFound, URDFError


def test_from_catalogue_loads_by_name_and_from_urdf_points_to_it() -> None:
    robot = Robot.from_catalogue("ur5")
    assert robot.name == "ur5" and "tool0" in robot.link_names and robot.package_dirs
    with pytest.raises(URDFError, match=r"Robot\.from_catalogue\('ur5'\)"):
        Robot.from_urdf("ur5")
    with pytest.raises(RobotNotFound, match="panda"):
        Robot.from_catalogue("ur55")


def test_parameter_set_takes_a_string_as_a_list(planar) -> None:  # type: ignore[no-untyped-def]
    as_list = ParameterSet(planar, ["joint2.x", "ee_joint.*"])
    as_text = ParameterSet(planar, "joint2.x, ee_joint.*")
    assert as_text.names == as_list.names and len(as_text) >= 2
    assert ParameterSet(planar, "joint2.x").names == ["joint2.x"]


def test_for_arms_is_the_arm_settings_and_takes_overrides() -> None:
    assert ControllerSettings.for_arms() == ARM_SETTINGS
    assert ControllerSettings.for_arms("stack") == ARM_STACK_SETTINGS
    gated = ControllerSettings.for_arms(outlier_ratio=5.0)
    assert gated.outlier_ratio == 5.0 and gated.information == "sum" and gated.absolute_points


@pytest.fixture(scope="module")
def setup():  # type: ignore[no-untyped-def]
    return arm_experiment(Robot.from_catalogue("ur10"), axes="x,y,z", duration=0.5, rate=200.0)


def test_setup_and_run_true_values_are_named_apart(setup) -> None:  # type: ignore[no-untyped-def]
    result = setup.run()
    assert setup.selection_true.shape == (len(setup.selection),)
    np.testing.assert_array_equal(result.phi_true, setup.beta_true)
    assert len(result.phi_true) < len(setup.selection_true)  # some absorbed into base ones
    with pytest.warns(DeprecationWarning, match="selection_true"):
        old = setup.phi_true
    np.testing.assert_array_equal(old, setup.selection_true)


def test_one_export_from_the_run(setup, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    result = setup.run()
    from_run = setup.write_calibrated_urdf(result, tmp_path / "a.urdf").read_bytes()
    from_beta = setup.write_calibrated_urdf(result.phi_final, tmp_path / "b.urdf").read_bytes()
    assert from_run == from_beta == setup.calibrated_urdf(result.phi_final)
    calibrated = Robot.from_urdf(tmp_path / "a.urdf")
    np.testing.assert_allclose(setup.parameters.read(calibrated.model), result.phi_final)


def test_experiment_refuses_what_arm_experiment_reduces(setup) -> None:  # type: ignore[no-untyped-def]
    e = setup.experiment
    with pytest.raises(NotIdentifiable, match="base parameters") as error:
        Experiment(setup.nominal, setup.true_robot, setup.selection, e.task, e.trajectory,
                   e.settings, q0=e.q0, duration=0.1)  # fmt: skip
    assert set(error.value.parameters) == set(setup.report.unidentifiable)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Experiment(setup.nominal, setup.true_robot, setup.parameters, e.task, e.trajectory,
                   e.settings, q0=e.q0, duration=0.1)  # fmt: skip
        Experiment(setup.nominal, setup.true_robot, setup.selection, e.task, e.trajectory,
                   e.settings, q0=e.q0, duration=0.1, check_identifiable=False)  # fmt: skip
