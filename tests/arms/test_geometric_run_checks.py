"""What simulate --model says about a run's conditioning and joint limits."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.model.robot import Robot


@pytest.fixture(scope="module")
def simulation():
    entry = get_robot("ur5")
    nominal = Robot.from_urdf(entry.urdf_path)
    return simulate_geometry(nominal, "tool0", "x,y,z,rx,ry,rz", None, "full", duration=0.5,
                             rate=250.0, batch=False)  # fmt: skip


def test_a_well_conditioned_run_inside_its_limits_says_so(simulation):
    summary = simulation.summary
    assert summary["joint_limits_exceeded"] == {}
    assert summary["sigma_min_jhat"]["damped_steps"] == 0
    lines = simulation.lines()
    assert "sigma_min(Jhat) stayed above the damping threshold 0.001" in lines
    assert not any("URDF joint limits" in line for line in lines)


def test_damped_steps_and_limits_left_are_reported(simulation):
    run = simulation.run
    sigma = np.full(len(run.t), np.nan)  # NaN: certified above the threshold
    sigma[[10, 11, 12]] = [5e-4, 2e-4, 4e-3]  # two damped steps, one computed but above
    q = run.q.copy()
    robot = simulation.experiment.geometry.robot
    i = robot.model.joints[robot.joint_id("elbow_joint")].idx_q
    upper = robot.model.upperPositionLimit[i]
    q[20, i] = upper + 0.5
    changed = replace(simulation, run=replace(run, sigma_min=sigma, q=q))
    c = changed.summary["sigma_min_jhat"]
    assert c["damped_steps"] == 2 and c["min"] == 2e-4 and c["t_min_s"] == run.t[11]
    assert changed.summary["joint_limits_exceeded"]["elbow_joint"]["reached"][1] == upper + 0.5
    lines = changed.lines()
    assert any("below the damping threshold 0.001 on 2 steps (min 0.0002 at" in x for x in lines)
    assert any(x.startswith("WARNING: the run left the URDF joint limits") and "elbow_joint" in x
               for x in lines)  # fmt: skip
