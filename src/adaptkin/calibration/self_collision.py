r"""Self-collision of an arm from its URDF's collision geometry, through Pinocchio (coal).

:class:`SelfCollision` loads the URDF's ``<collision>`` elements
(``pinocchio.buildGeomFromUrdf(..., COLLISION, package_dirs)``, meshes resolved through the
robot's ``package_dirs``: nothing is downloaded), adds every pair of geometry objects and
removes

* with an SRDF: the pairs its ``<disable_collisions>`` list (``pinocchio.removeCollisionPairs``;
  example-robot-data ships SRDFs for its arms, e.g. ``ur_description/srdf/ur5.srdf``);
* without one: the pairs carried by the same joint or by a joint and its parent (links in
  contact by construction).

A configuration is in self-collision when any kept pair intersects
(``pinocchio.computeCollisions``). Only the arm's own geometry is checked: the table, the
tracker and the robot's surroundings are not in the URDF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, URDFError
from adaptkin.model.robot import Robot

__all__ = ["SelfCollision"]


class SelfCollision:
    """The self-collision check of a robot (module docstring).

    Args:
        robot: Loaded from a URDF file, its ``package_dirs`` resolving the meshes.
        srdf: Optional SRDF whose ``<disable_collisions>`` pairs are not checked.

    Raises:
        URDFError: No URDF file, no collision geometry in it, or meshes that do not resolve.
        InvalidArgument: The SRDF cannot be read.
    """

    def __init__(self, robot: Robot, srdf: str | Path | None = None) -> None:
        if robot.urdf_path is None:
            raise URDFError("self-collision needs the robot's URDF file")
        self.model = robot.model
        try:
            geometry = pin.buildGeomFromUrdf(
                self.model,
                str(robot.urdf_path),
                pin.COLLISION,
                package_dirs=[str(p) for p in robot.package_dirs],
            )
        except (ValueError, RuntimeError) as error:
            raise URDFError(
                f"the collision geometry of {robot.urdf_path} does not load ({error}); give "
                "--package-dir folders that resolve its meshes"
            ) from None
        if geometry.ngeoms < 2:
            raise URDFError(
                f"{robot.urdf_path} has {geometry.ngeoms} collision geometries: no self-collision "
                "to check"
            )
        geometry.addAllCollisionPairs()
        if srdf is not None:
            if not Path(srdf).is_file():
                raise InvalidArgument("srdf", f"no file {srdf}")
            pin.removeCollisionPairs(self.model, geometry, str(srdf))
        else:
            self._remove_adjacent(geometry)
        self.geometry = geometry
        self.pairs = len(geometry.collisionPairs)
        self._data = self.model.createData()
        self._geometry_data = pin.GeometryData(geometry)

    def _remove_adjacent(self, geometry: pin.GeometryModel) -> None:
        parents = self.model.parents
        objects = geometry.geometryObjects
        for pair in list(geometry.collisionPairs):
            a, b = objects[pair.first].parentJoint, objects[pair.second].parentJoint
            if a == b or parents[a] == b or parents[b] == a:
                geometry.removeCollisionPair(pair)

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether the full configuration ``q`` (nq,) is in self-collision."""
        return bool(
            pin.computeCollisions(
                self.model, self._data, self.geometry, self._geometry_data, q, True
            )
        )

    def free(self, Q: np.ndarray) -> np.ndarray:
        """Mask (K,) of the configurations (K, nq) that are collision-free."""
        return np.array([not self.in_collision(q) for q in np.asarray(Q, dtype=float)])
