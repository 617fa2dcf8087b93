"""The two-robot Meshcat scene: the true arm and its current estimate, plus end-effector paths.

The scene (node paths under ``/meshcat/adaptkin``, :data:`ROOT`):

- ``true``: the true arm at the measured configuration ``q(t)``, with its own visual meshes
  (DAE keep their own materials) or, for an arm without meshes, links drawn from the
  kinematics in grey;
- ``estimate``: the *estimated* arm ``parameters.apply(nominal, phi_hat(t))`` at the same ``q(t)``,
  as a translucent orange ghost. Its meshes are the URDF's collision meshes (STL) or any mesh
  loaded through trimesh and sent as triangles, so that the colour and opacity apply (DAE visuals
  ignore colour overrides); an arm without meshes gets the kinematic drawing: a cylinder between
  consecutive joint origins and from the last joint to the task frame, a sphere at each joint.
  The cylinders' lengths follow ``phi_hat``, so a wrong link length is visible (see
  :mod:`adaptkin.views.arm_drawing`);
- ``markers/desired`` and ``markers/measured``: spheres at the current point of each path;
- ``paths/desired`` (green) and ``paths/measured`` (blue): end-effector paths. Desired positions
  are given on the task axes only; the other coordinates of the desired path are taken from the
  measured position.

Frames: the world frame is the URDF root link's frame (Meshcat's z is up); the whole ``adaptkin``
node is shifted to centre the camera (see :meth:`ComparisonScene.frame_camera`). Units: metres.

``captureImage()`` is never called (it hangs on the live server), and the camera is placed with
``set_property`` on ``/Cameras/default/rotated/<object>`` (pin 4.1's camera helpers raise with
meshcat 0.3.2).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.views.arm_drawing import ArmDrawing, NodePose
from adaptkin.views.meshcat_extra import require_meshcat

__all__ = [
    "DESIRED_COLOR",
    "GHOST_COLOR",
    "GHOST_OPACITY",
    "MEASURED_COLOR",
    "POSITION_AXES",
    "ROOT",
    "TRUE_COLOR",
    "ComparisonScene",
]

#: Ghost (estimated arm) colour, 0xRRGGBB: a saturated orange, easy to tell from the grey true arm.
GHOST_COLOR = 0xFF7F0E
#: Ghost opacity (0 transparent .. 1 opaque).
GHOST_OPACITY = 0.45
#: Colour of the true arm's skeleton, 0xRRGGBB (its meshes keep their own colours).
TRUE_COLOR = 0x7F7F7F
#: Colour of the desired path and marker, 0xRRGGBB.
DESIRED_COLOR = 0x2CA02C
#: Colour of the measured path and marker, 0xRRGGBB.
MEASURED_COLOR = 0x1F77B4
#: Name of the scene's node under ``/meshcat``.
ROOT = "adaptkin"
#: World coordinate index of each position task axis (orientation axes have no point on a path).
POSITION_AXES = {"x": 0, "y": 1, "z": 2}


class ComparisonScene:
    """The true arm and the estimated ghost at the same configuration, plus end-effector paths.

    Args:
        nominal: Nominal robot (structure and ``phi_0``); its copy is the ghost.
        true_robot: The true arm (copied).
        parameters: The estimated parameters (built on ``nominal``); None for a subclass that
            writes its ghost itself (:meth:`write_estimate`, as
            :class:`~adaptkin.views.geometric_scene.GeometricScene` does).
        frame: Task frame name.
        ghost_color: Ghost colour, 0xRRGGBB.
        ghost_opacity: Ghost opacity, 0 (transparent) .. 1 (opaque).
        style: ``"auto"``, ``"meshes"`` or ``"skeleton"`` (see :class:`ArmDrawing`); the ghost is
            a skeleton whenever the true arm is.
        error_scale: Draw the ghost with its error ``phi_hat - phi_ref`` multiplied by this
            factor, ``phi_ref + s (phi_hat - phi_ref)`` [m], so that a millimetre error shows
            (``phi_ref``: :attr:`reference`, the true values of the estimated parameters; 1 draws
            the estimate itself). Said in the legend of the recorded page.

    Attributes:
        reference: ``phi_ref`` (p,) [m], set by :meth:`from_experiment` or by the run drawn
            (``RunResult.phi_true``); None, or NaN entries, leave those estimates unscaled.

    Raises:
        InvalidArgument: ``error_scale`` is not a finite number > 0.
    """

    def __init__(
        self,
        nominal: Robot,
        true_robot: Robot,
        parameters: ParameterSet | None,
        frame: str,
        ghost_color: int = GHOST_COLOR,
        ghost_opacity: float = GHOST_OPACITY,
        style: str = "auto",
        error_scale: float = 1.0,
    ) -> None:
        if not (np.isfinite(error_scale) and error_scale > 0):
            raise InvalidArgument("error_scale", f"must be a finite factor > 0, got {error_scale}")
        self.error_scale = float(error_scale)
        self.reference: np.ndarray | None = None
        self.parameters = parameters
        self.true_robot = true_robot.copy()
        self.estimate = nominal.copy()
        self.true_frame = self.true_robot.frame_id(frame)
        self.ghost_color = ghost_color
        self.true_arm = ArmDrawing(
            self.true_robot, self.true_frame, False, TRUE_COLOR, 1.0, style=style, radius=0.018
        )
        self.ghost = ArmDrawing(
            self.estimate,
            self.estimate.frame_id(frame),
            True,
            ghost_color,
            ghost_opacity,
            style="skeleton" if not self.true_arm.parts else style,
            radius=0.03,
        )

    @classmethod
    def from_experiment(cls, experiment: Any, **kwargs: Any) -> ComparisonScene:
        """The scene of an :class:`~adaptkin.sim.experiment.Experiment`.

        Args:
            experiment: Gives the nominal and true robots, the parameters and the task frame.
            kwargs: Scene options (``ghost_color``, ``ghost_opacity``, ``style``).
        """
        scene = cls(
            experiment.nominal,
            experiment.true_robot,
            experiment.parameters,
            experiment.task.frame,
            **kwargs,
        )
        scene.reference = np.asarray(experiment.phi_true, dtype=float)
        return scene

    def shown(self, phi_hat: np.ndarray) -> np.ndarray:
        """The parameters the ghost is drawn with: ``phi_ref + s (phi_hat - phi_ref)`` [m]."""
        phi_hat = np.asarray(phi_hat, dtype=float)
        if self.error_scale == 1.0 or self.reference is None:
            return phi_hat
        reference = np.where(np.isfinite(self.reference), self.reference, phi_hat)
        return reference + self.error_scale * (phi_hat - reference)

    def legend(self) -> list[tuple[int, str]]:
        """``(0xRRGGBB, label)`` of each kind of object in the scene."""
        ghost = "estimate (ghost)" + (
            f", error x {self.error_scale:g}" if self.error_scale != 1.0 else ""
        )
        return [
            (TRUE_COLOR, "true arm"),
            (self.ghost_color, ghost),
            (DESIRED_COLOR, "desired path"),
            (MEASURED_COLOR, "measured path"),
        ]

    def add_to(self, vis: Any) -> None:
        """Create both arms and the two markers under ``vis[ROOT]`` (a meshcat visualizer)."""
        g = require_meshcat().geometry
        root = vis[ROOT]
        self.true_arm.add_to(root["true"])
        self.ghost.add_to(root["estimate"])
        for name, color in (("desired", DESIRED_COLOR), ("measured", MEASURED_COLOR)):
            root["markers"][name].set_object(g.Sphere(0.025), g.MeshLambertMaterial(color=color))

    def set_paths(self, vis: Any, desired: np.ndarray, measured: np.ndarray) -> None:
        """Draw the desired and measured end-effector paths.

        Args:
            vis: A meshcat visualizer.
            desired: Desired points (K, 3) [m], world frame; fewer than 2 draw nothing.
            measured: Measured points (K', 3) [m], world frame; fewer than 2 draw nothing.
        """
        g = require_meshcat().geometry
        root = vis[ROOT]["paths"]
        for name, points, color in (
            ("desired", desired, DESIRED_COLOR),
            ("measured", measured, MEASURED_COLOR),
        ):
            if len(points) >= 2:
                geometry = g.PointsGeometry(np.asarray(points, dtype=np.float32).T)
                root[name].set_object(g.Line(geometry, g.LineBasicMaterial(color=color)))

    def poses(
        self, q: np.ndarray, phi_hat: np.ndarray, desired: np.ndarray | None = None
    ) -> list[NodePose]:
        """Every animated node's pose with the estimate ``phi_hat`` written into the ghost.

        Args:
            q: Measured configuration (nq,) [rad, m], shared by both arms.
            phi_hat: Estimated parameters [m] (the ghost is drawn with :meth:`shown`).
            desired: Desired end-effector position (3,) [m], world frame; None leaves the desired
                marker out.

        Returns:
            (node path under :data:`ROOT`, 4x4 world pose [m], scale (3,) or None) per node.
        """
        self.write_estimate(self.shown(phi_hat))
        out = [(f"true/{n}", T, s) for n, T, s in self.true_arm.poses(q)]
        out += [(f"estimate/{n}", T, s) for n, T, s in self.ghost.poses(q)]
        tip = np.eye(4)
        tip[:3, 3] = self.true_robot.data.oMf[self.true_frame].translation
        out.append(("markers/measured", tip, None))
        if desired is not None:
            mark = np.eye(4)
            mark[:3, 3] = desired
            out.append(("markers/desired", mark, None))
        return out

    def write_estimate(self, phi: np.ndarray) -> None:
        """Write the parameters the ghost is drawn with into its model (``phi`` [m]).

        Raises:
            InvalidArgument: The scene has no parameter set to write.
        """
        if self.parameters is None:
            raise InvalidArgument("parameters", "the scene was built without a parameter set")
        self.parameters.write(self.estimate.model, phi)

    def joint_points(self, q: np.ndarray) -> np.ndarray:
        """World positions (njoints, 3) [m] of the true arm's joint origins at ``q`` (the
        universe's included), to frame the camera."""
        robot = self.true_robot
        pin.forwardKinematics(robot.model, robot.data, q)
        return np.array([robot.data.oMi[j].translation for j in range(robot.model.njoints)])

    def tip(self, q: np.ndarray) -> np.ndarray:
        """World position [m] of the true arm's task frame at ``q`` (3,)."""
        return self.true_robot.frame_position(q, self.true_frame)

    def apply(self, vis: Any, poses: list[NodePose]) -> None:
        """Send poses (as :meth:`poses` returns them) to a visualizer, scale included."""
        root = vis[ROOT]
        for path, T, scale in poses:
            root[path].set_transform(T if scale is None else T @ np.diag([*scale, 1.0]))

    def frame_camera(self, vis: Any, points: np.ndarray) -> None:
        """Frame the points (N, 3) [m]: from above for a flat scene, obliquely otherwise.

        Meshcat 0.3.2's orbit controls always look at the world origin, so the scene (the
        ``adaptkin`` node) is shifted by ``-center`` instead of moving the camera's target, and
        the world axes and the grid (which would cut through the shifted arm) are hidden.
        """
        center, extent = _bounds(points)
        distance = max(0.9 * extent, 0.5)
        flat = np.ptp(points[:, 2]) < 0.05 * max(extent, 1e-3)
        if flat:  # planar arm in the xy plane: look down, slightly tilted
            offset = distance * np.array([0.0, -0.01, 1.0])
        else:
            offset = distance * np.array([1.0, 0.75, 0.6])
        shift = pin.SE3(np.eye(3), -center).homogeneous
        vis[ROOT].set_transform(shift)
        vis["/Axes"].set_property("visible", False)
        vis["/Grid"].set_property("visible", False)  # the grid stays at z = 0, the arm moved
        # the camera object lives in three.js axes (y up): world (x, y, z) -> (x, z, -y)
        position = [float(offset[0]), float(offset[2]), float(-offset[1])]
        vis["/Cameras/default/rotated/<object>"].set_property("position", position)


def _bounds(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) [m] and largest side [m] of the points' axis-aligned bounding box."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return 0.5 * (lo + hi), float(np.max(hi - lo))
