r"""The full geometric model's scene: the true arm at ``theta_true``, the ghost at ``theta_hat(t)``.

The same scene as :class:`~adaptkin.views.comparison_scene.ComparisonScene` (nodes, colours,
paths, camera, animation, overlay), with the full model's parameters
(:mod:`adaptkin.model.geometry_parameters`) written into both arms:

- ``true``: the arm whose URDF origins carry ``theta_true`` (translations, rotations and joint
  offsets, :meth:`~adaptkin.model.geometric_model.GeometricModel.robot_at`), drawn at the
  measured ``q(t)`` and placed at the true base pose ``T_b(theta_true)``;
- ``estimate``: the ghost, the arm of ``theta_hat(t)`` (every joint placement and frame placement
  of ``robot_at(theta_hat)`` copied into the ghost's model, so meshes keep their frames), at the
  same ``q(t)`` and placed at the *estimated* base pose ``T_b(theta_hat)``;
- ``markers/measured``: the true marker ``x = R_b (oMf m) + t_b`` (the point the tracker
  measures, without its noise) and ``markers/estimate`` (ghost colour): the ghost's marker, the
  point the estimated model predicts;
- ``paths/desired``: the desired path, the excitation through the model at the initial
  estimate (the run's)
  (:mod:`adaptkin.sim.geometric_experiment`); ``paths/measured``: the true marker's path.

Frames: the world frame is the measurement (tracker) frame. Without base parameters ``T_b`` is
the model's nominal base (the identity unless the model was given one), so both arms stand in the
URDF root's frame as in the translation model's scene. Units: metres, radians.

With ``error_scale = s`` the ghost is drawn at ``theta_true + s (theta_hat - theta_true)``
(every kind, lengths and angles alike), as the translation model's scene scales ``phi_hat``.

Gravity compliances (:mod:`adaptkin.model.compliance`): each arm is drawn at its own deflected
configuration, the true arm's by the true arm's model (``truth``, e.g. a compliant simulated
arm's :attr:`~adaptkin.sim.geometric_experiment.GeometricExperiment.true_geometry`), the ghost's
by the compliances of ``theta_hat``, so the marker drawn is the point the tracker measures.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.robot import Robot
from adaptkin.views.arm_drawing import NodePose
from adaptkin.views.comparison_scene import (
    DESIRED_COLOR,
    GHOST_COLOR,
    GHOST_OPACITY,
    MEASURED_COLOR,
    ROOT,
    TRUE_COLOR,
    ComparisonScene,
)
from adaptkin.views.meshcat_extra import require_meshcat

__all__ = ["GeometricScene", "PlacementCopy"]


class PlacementCopy:
    """Copies every joint placement and frame placement of a model of the same URDF.

    ``robot_at(theta)`` returns a new Pinocchio model with the estimate's origins; this writes
    its placements into the viewer's model of the nominal URDF, which keeps its meshes and
    data. Joints are
    matched by name, frames by name and type, once.

    Args:
        target: The model written into (edited in place).
        source: A model of the same URDF with other origins.

    Raises:
        InvalidArgument: A joint or frame of ``target`` is not in ``source``.
    """

    def __init__(self, target: pin.Model, source: pin.Model) -> None:
        self.target = target
        self.joints = [
            (j, int(source.getJointId(target.names[j]))) for j in range(1, target.njoints)
        ]
        self.frames = [
            (f, int(source.getFrameId(frame.name, frame.type)))
            for f, frame in enumerate(target.frames)
        ]
        if any(s >= source.njoints for _, s in self.joints) or any(
            s >= source.nframes for _, s in self.frames
        ):
            raise InvalidArgument("source", "not a model of the target's URDF (names differ)")

    def write(self, source: pin.Model) -> None:
        """Copy ``source``'s placements into the target."""
        for j, s in self.joints:
            self.target.jointPlacements[j] = source.jointPlacements[s]
        for f, s in self.frames:
            self.target.frames[f].placement = source.frames[s].placement


class GeometricScene(ComparisonScene):
    """The full model's true arm and estimated ghost (module docstring).

    Args:
        geometry: The model (nominal robot loaded from a URDF file, the selected parameters).
        theta_true: The true arm's parameters (p,), ``geometry``'s vector.
        ghost_color, ghost_opacity, style, error_scale: As :class:`ComparisonScene`
            (``error_scale`` scales ``theta_hat - theta_true``).
        truth: The true arm's model (``geometry``'s vector), when it deflects otherwise than
            ``geometry`` at ``theta_true`` (a simulated arm's unselected compliances).

    Raises:
        InvalidArgument: ``theta_true`` is not ``p`` finite values, or a bad scene option.
    """

    def __init__(
        self,
        geometry: GeometricModel,
        theta_true: np.ndarray,
        ghost_color: int = GHOST_COLOR,
        ghost_opacity: float = GHOST_OPACITY,
        style: str = "auto",
        error_scale: float = 1.0,
        truth: GeometricModel | None = None,
    ) -> None:
        self.geometry = geometry
        self.truth = geometry if truth is None else truth
        self.theta_true = geometry.check(theta_true, "theta_true").copy()
        true_robot = geometry.robot.copy()
        truth = geometry.robot_at(self.theta_true).model
        PlacementCopy(true_robot.model, truth).write(truth)
        super().__init__(
            geometry.robot, true_robot, None, geometry.frame, ghost_color, ghost_opacity, style,
            error_scale,
        )  # fmt: skip
        self.reference = self.theta_true.copy()
        self._copy = PlacementCopy(self.estimate.model, truth)
        self._true_base = geometry.base_pose(self.theta_true).homogeneous
        self._true_marker = geometry.marker_position(self.theta_true)
        self._shown = self.theta_true.copy()

    @classmethod
    def from_experiment(cls, experiment: Any, **kwargs: Any) -> GeometricScene:
        """The scene of a :class:`~adaptkin.sim.geometric_experiment.GeometricExperiment`
        (its ``geometry``, ``theta_true`` and ``true_geometry``)."""
        return cls(experiment.geometry, experiment.theta_true, truth=experiment.true_geometry,
                   **kwargs)  # fmt: skip

    def legend(self) -> list[tuple[int, str]]:
        """``(0xRRGGBB, label)`` of each kind of object in the scene."""
        ghost = "estimate (ghost, its base pose and marker)" + (
            f", error x {self.error_scale:g}" if self.error_scale != 1.0 else ""
        )
        return [
            (TRUE_COLOR, "true arm (true base pose)"),
            (self.ghost_color, ghost),
            (DESIRED_COLOR, "desired path"),
            (MEASURED_COLOR, "measured marker path"),
        ]

    def add_to(self, vis: Any) -> None:
        """Both arms, the desired and measured markers, and the ghost's marker."""
        super().add_to(vis)
        g = require_meshcat().geometry
        material = g.MeshLambertMaterial(color=self.ghost_color, opacity=0.8, transparent=True)
        vis[ROOT]["markers"]["estimate"].set_object(g.Sphere(0.02), material)

    def write_estimate(self, phi: np.ndarray) -> None:
        """Write ``theta`` (p,) into the ghost: the placements of ``robot_at(theta)``."""
        theta = self.geometry.check(phi, "theta_hat")
        self._copy.write(self.geometry.robot_at(theta).model)
        self._shown = theta.copy()

    def poses(
        self, q: np.ndarray, phi_hat: np.ndarray, desired: np.ndarray | None = None
    ) -> list[NodePose]:
        """Every animated node's pose with ``theta_hat`` written into the ghost.

        Args:
            q: Measured configuration (nq,) [rad, m], shared by both arms.
            phi_hat: The estimate ``theta_hat`` (p,) (drawn with :meth:`shown`).
            desired: Desired marker position (3,) [m], measurement frame; None leaves it out.

        Returns:
            (node path under :data:`ROOT`, 4x4 pose in the measurement frame [m], scale or
            None) per node.
        """
        self.write_estimate(self.shown(phi_hat))
        base_hat = self.geometry.base_pose(self._shown).homogeneous
        q_true, q_hat = self._deflected(self.truth, self.theta_true, q), self._deflected(
            self.geometry, self._shown, q)  # fmt: skip
        out = [(f"true/{n}", self._true_base @ T, s) for n, T, s in self.true_arm.poses(q_true)]
        out += [(f"estimate/{n}", base_hat @ T, s) for n, T, s in self.ghost.poses(q_hat)]
        marker_hat = self.geometry.marker_position(self._shown)
        points = {
            "measured": _marker(self.true_robot, self.true_frame, self._true_base,
                                self._true_marker),
            "estimate": _marker(self.estimate, self.ghost.frame, base_hat, marker_hat),
        }  # fmt: skip
        if desired is not None:
            points["desired"] = np.asarray(desired, dtype=float)
        for name, point in points.items():
            mark = np.eye(4)
            mark[:3, 3] = point
            out.append((f"markers/{name}", mark, None))
        return out

    def tip(self, q: np.ndarray) -> np.ndarray:
        """The true marker [m] in the measurement frame at ``q`` (3,)."""
        robot = self.true_robot
        pin.framesForwardKinematics(robot.model, robot.data,
                                    self._deflected(self.truth, self.theta_true, q))  # fmt: skip
        return _marker(robot, self.true_frame, self._true_base, self._true_marker)

    def joint_points(self, q: np.ndarray) -> np.ndarray:
        """The true arm's joint origins (njoints, 3) [m] in the measurement frame at ``q``."""
        points = super().joint_points(self._deflected(self.truth, self.theta_true, q))
        return points @ self._true_base[:3, :3].T + self._true_base[:3, 3]

    @staticmethod
    def _deflected(model: GeometricModel, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``q`` (nq,) deflected by ``model``'s compliances at ``theta`` (``q`` without)."""
        return model.deflected(np.asarray(q, dtype=float).reshape(1, -1), theta)[0][0]


def _marker(robot: Robot, frame: int, base: np.ndarray, marker: np.ndarray) -> np.ndarray:
    """``R_b (oMf m) + t_b`` [m] from the frame placements already in ``robot.data``."""
    oMf = robot.data.oMf[frame]
    return base[:3, :3] @ (oMf.rotation @ marker + oMf.translation) + base[:3, 3]
