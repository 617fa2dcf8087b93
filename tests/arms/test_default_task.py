"""The default task of ``adaptkin simulate`` on every catalogue arm, and hints that can be
followed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import robot_names
from adaptkin.arms.default_task import default_task
from adaptkin.arms.setup import chain_joints, default_frame, load_robot
from adaptkin.exceptions import InvalidTask
from adaptkin.model.task import Task


@pytest.mark.parametrize("name", robot_names())
def test_simulate_defaults_run_on_every_catalogue_arm(name: str, tmp_path: Path) -> None:
    """A short run with every default: exit 0, a square task as the module says, the estimate
    already closer to the true arm than the nominal model on held-out configurations."""
    out = tmp_path / name
    args = ["simulate", "--robot", name, "--duration", "0.4", "--rate", "250", "--no-plots"]
    result = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "default task:" in result.output
    run = np.load(out / "run.npz")
    axes, joints = list(run["axes"]), list(run["joints"])
    robot = load_robot(name)
    chain = chain_joints(robot, default_frame(robot))
    assert len(axes) == len(joints) and set(joints) <= set(chain)
    if len(chain) == 6:
        assert axes == ["x", "y", "z", "rx", "ry", "rz"] and joints == chain
    elif len(chain) > 3:
        assert axes == ["x", "y", "z"]
    rms = json.loads((out / "validation.json").read_text())["position_rms_mm"]
    assert rms["calibrated"] < rms["nominal"]


@pytest.mark.parametrize("name", robot_names())
@pytest.mark.parametrize("axes", ["x,y,z", "x,y,z,rx,ry,rz"])
def test_a_task_too_large_for_the_chain_names_axes_that_work(name: str, axes: str) -> None:
    """Either the axes get joints, or the error's ``--axes`` suggestion is itself accepted."""
    robot = load_robot(name)
    frame = default_frame(robot)
    try:
        chosen = default_task(robot, frame, axes)
    except InvalidTask as error:
        suggestion = str(error).split("--axes ")[-1]
        chosen = default_task(robot, frame, suggestion)
        assert len(chosen.axes) <= len(chain_joints(robot, frame))
    task = Task.create(robot, frame, chosen.axes, chosen.joints)
    assert task.dim == task.n_joints


def test_double_pendulum_gets_its_two_dimensional_task() -> None:
    """link2 sits on joint 2's axis: no 2-D position task exists, the default mixes z or y with
    the rotation about x, which both joints move."""
    robot = load_robot("double_pendulum")
    chosen = default_task(robot, "link2")
    assert len(chosen.axes) == 2 and "rx" in chosen.axes
    with pytest.raises(InvalidTask, match="singular"):
        default_task(robot, "link2", "y,z")


def test_longer_chain_takes_a_subset_that_conditions_the_task(planar) -> None:  # type: ignore[no-untyped-def]
    """The planar 2-link arm with a 1-D task: one of its joints, named in the note."""
    chosen = default_task(planar, "ee_link", "x")
    assert len(chosen.joints) == 1 and chosen.joints[0] in chosen.note
