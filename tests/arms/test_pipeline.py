"""simulate_arm is the simulate command as a function: same outputs, in memory and on disk."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.pipeline import simulate_arm
from adaptkin.arms.setup import load_robot
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot
from adaptkin.sim.run_result import RunResult

ARGS = {"axes": "x,y,z,rx,ry,rz", "duration": 2.0, "rate": 200.0, "noise_std": 1e-4, "seed": 1}


@pytest.fixture(scope="module")
def simulation():
    return simulate_arm(load_robot("ur5"), **ARGS)


def test_simulate_arm_returns_what_the_command_reports(simulation) -> None:
    setup, result, validation = simulation.setup, simulation.result, simulation.validation
    assert simulation.identifiability is setup.report
    assert result.phi_hat.shape == (401, len(setup.parameters))
    assert simulation.summary["phi_final"] == result.phi_final.tolist()
    assert validation.rms_calibrated_mm < validation.rms_nominal_mm
    assert validation.parameter_names == setup.parameters.names
    assert simulation.calibrated_urdf.lstrip().startswith(b"<")
    assert simulation.true_urdf is not None  # the truth was drawn from the nominal arm


def test_written_files_are_the_commands(simulation, tmp_path: Path) -> None:
    written = simulation.write(tmp_path / "function")
    assert written == [
        "run.npz",
        "summary.json",
        "identifiability.json",
        "calibrated.urdf",
        "true.urdf",
        "validation.json",
    ]
    command = ["simulate", "--robot", "ur5", "--axes", ARGS["axes"], "--duration", "2",
               "--rate", "200", "--noise", "1e-4", "--seed", "1", "--no-plots",
               "--out", str(tmp_path / "command")]  # fmt: skip
    result = CliRunner().invoke(main, command)
    assert result.exit_code == 0, result.output
    for name in written[1:]:
        assert (tmp_path / "function" / name).read_bytes() == (
            tmp_path / "command" / name
        ).read_bytes(), name
    ours, theirs = (RunResult.load(tmp_path / d / "run.npz") for d in ("function", "command"))
    np.testing.assert_array_equal(ours.phi_hat, theirs.phi_hat)
    back = Robot.from_urdf(tmp_path / "function" / "calibrated.urdf")
    np.testing.assert_allclose(
        simulation.setup.parameters.read(back.model), simulation.result.phi_final, atol=1e-12
    )
    assert json.loads((tmp_path / "function" / "validation.json").read_text()) == {
        **simulation.validation.to_dict(),
        "off_branch": [],  # a chain: the calibration moves nothing off it
    }


def test_a_given_true_arm_writes_no_true_urdf_and_bounds_apply() -> None:
    nominal = load_robot("panda")
    truth = load_robot("panda")
    run = simulate_arm(
        nominal,
        joints="panda_joint1,panda_joint2,panda_joint4",
        true_robot=truth,
        information="stack",
        paper_stack=True,
        bounds=(-1.0, 1.0),
        duration=0.5,
        rate=100.0,
    )
    assert run.true_urdf is None
    settings = run.setup.experiment.settings
    assert settings.information == "stack" and not settings.absolute_points
    assert np.all(np.asarray(settings.bounds[0]) == -1.0)
    assert run.validation.rms_nominal_mm == pytest.approx(0.0, abs=1e-9)  # truth = nominal


def test_unknown_information_is_rejected() -> None:
    with pytest.raises(InvalidArgument, match="information"):
        simulate_arm(load_robot("ur5"), information="all", duration=0.1)
