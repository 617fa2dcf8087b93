"""limit_excursions: where a run leaves the URDF's joint position limits."""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.joint_ranges import limit_excursions, limit_lines
from adaptkin.model.robot import Robot

URDF = """<?xml version="1.0"?>
<robot name="limits">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="a"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="bend" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
"""


def test_only_the_joints_beyond_their_limits_are_named(tmp_path):
    path = tmp_path / "limits.urdf"
    path.write_text(URDF)
    robot = Robot.from_urdf(path)
    inside = robot.configurations(["slide", "bend", "spin"],
                                  np.array([[0.0, -1.0, 3.0], [0.5, 1.0, -3.0]]))  # fmt: skip
    assert limit_excursions(robot, inside) == {}
    beyond = robot.configurations(["slide", "bend", "spin"],
                                  np.array([[0.2, -1.3, 3.1], [0.6, 0.5, -3.1]]))  # fmt: skip
    found = limit_excursions(robot, beyond)
    assert set(found) == {"slide", "bend"}  # the continuous joint has no limits
    np.testing.assert_allclose(found["bend"]["reached"], [-1.3, 0.5])
    assert found["bend"]["limits"] == [-1.0, 1.0]
    np.testing.assert_allclose(found["slide"]["reached"], [0.2, 0.6])
    assert limit_lines(found)[1] == "bend: reached [-1.30, 0.50], URDF limits [-1.00, 1.00]"
