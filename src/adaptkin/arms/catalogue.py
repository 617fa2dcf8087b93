"""The catalogue of example-robot-data arms, now :mod:`adaptkin.model.catalogue` (below
:class:`adaptkin.model.robot.Robot`, so that ``Robot.from_catalogue`` can use it); this module
keeps the old import path."""

from adaptkin.model.catalogue import (
    RobotEntry,
    available_robots,
    get_robot,
    resolve_package_uri,
    robot_names,
)

__all__ = ["RobotEntry", "available_robots", "get_robot", "resolve_package_uri", "robot_names"]
