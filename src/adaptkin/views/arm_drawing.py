"""One arm drawn in Meshcat: its URDF meshes on their frames, or a skeleton from its kinematics.

Two styles, chosen per arm by :class:`ArmDrawing`:

- meshes: the URDF's geometry (visual for the true arm, collision for the ghost), each piece fixed
  to its parent frame. STL and OBJ go to meshcat as files; DAE visuals keep their own materials;
  a ghost's DAE, and any other format, is loaded through trimesh and sent as triangles so that the
  ghost's colour and opacity apply. URDF primitives (box, sphere, cylinder, capsule) become
  meshcat primitives;
- skeleton: a cylinder from each joint origin to its child joint's origin and from the task
  frame's parent joint to the task frame, a sphere at each joint and at the task frame. The
  cylinders have unit height and are scaled to the current segment length, so a drawing of an
  edited model shows the edited link lengths.

Frames: every pose is in the world frame, the URDF root link's frame (z up). Units: metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot
from adaptkin.views.meshcat_extra import require_meshcat

__all__ = ["ArmDrawing", "NodePose"]

#: A node pose: (node name, 4x4 world pose [m], scale (3,) to apply after it or None).
NodePose = tuple[str, np.ndarray, np.ndarray | None]


@dataclass
class _Part:
    """One rigid piece of an arm drawing attached to a frame.

    Attributes:
        name: Node name (unique within the arm).
        frame: Frame index in the drawn robot's model.
        offset: Placement of the piece in that frame (4, 4) [m].
        geometry: meshcat geometry.
        material: meshcat material; None keeps the mesh's own (DAE).
        scale: Static scale of the mesh (3,) [-].
    """

    name: str
    frame: int
    offset: np.ndarray
    geometry: Any
    material: Any
    scale: np.ndarray


def _material(g: Any, color: int, opacity: float) -> Any:
    """A Lambert material of ``color`` (0xRRGGBB), transparent when ``opacity`` < 1."""
    if opacity < 1.0:
        return g.MeshLambertMaterial(color=color, opacity=opacity, transparent=True)
    return g.MeshLambertMaterial(color=color)


def _rgb(rgba: np.ndarray) -> int:
    """0xRRGGBB of an RGBA colour with components in 0..1 (alpha ignored)."""
    r, gr, b = (int(round(255 * float(np.clip(c, 0, 1)))) for c in rgba[:3])
    return (r << 16) | (gr << 8) | b


def _mesh_geometry(g: Any, path: str, ghost: bool) -> tuple[Any, bool]:
    """A meshcat geometry of a mesh file; second value: whether materials apply to it."""
    suffix = Path(path).suffix.lower()
    if suffix == ".stl":
        return g.StlMeshGeometry.from_file(path), True
    if suffix == ".obj":
        return g.ObjMeshGeometry.from_file(path), True
    if suffix == ".dae" and not ghost:
        return g.DaeMeshGeometry.from_file(path), False
    import trimesh

    mesh: Any = trimesh.load(path, force="mesh")
    return g.TriangularMeshGeometry(np.asarray(mesh.vertices), np.asarray(mesh.faces)), True


def _shape_geometry(g: Any, shape: Any) -> tuple[Any, np.ndarray] | None:
    """meshcat geometry and extra placement (4, 4) of a coal primitive; None if unsupported.

    coal's cylinders and capsules lie along their z axis, meshcat's along y: the extra
    placement turns one onto the other. Capsules are drawn as cylinders.
    """
    kind = type(shape).__name__
    turn = np.eye(4)
    turn[:3, :3] = pin.utils.rotate("x", np.pi / 2)  # meshcat cylinders lie along y
    if kind == "Box":
        return g.Box(list(2 * np.asarray(shape.halfSide))), np.eye(4)
    if kind == "Sphere":
        return g.Sphere(float(shape.radius)), np.eye(4)
    if kind in ("Cylinder", "Capsule"):
        return g.Cylinder(2 * float(shape.halfLength), float(shape.radius)), turn
    return None


def _mesh_parts(robot: Robot, ghost: bool, color: int, opacity: float) -> list[_Part]:
    """Pieces of the URDF's geometry (visual for the true arm, collision for the ghost).

    Args:
        robot: The arm; its URDF is read again with its ``package_dirs`` (or example-robot-data's).
        ghost: Use the collision geometry (when there is any) and ``color``/``opacity``.
        color: Ghost colour, 0xRRGGBB. opacity: Ghost opacity, 0..1.

    Returns:
        The pieces, or an empty list when the URDF has no geometry or it cannot be loaded.
    """
    meshcat = require_meshcat()
    g = meshcat.geometry
    if robot.urdf_path is None:
        return []
    package_dirs = [str(d) for d in robot.package_dirs] or _default_package_dirs()
    try:
        urdf_model, collision, visual = pin.buildModelsFromUrdf(str(robot.urdf_path), package_dirs)
    except (RuntimeError, ValueError):
        return []
    geometry_model = collision if ghost and collision.ngeoms else visual
    if not geometry_model.ngeoms:
        return []
    parts = []
    for k, go in enumerate(geometry_model.geometryObjects):
        frame = urdf_model.frames[int(go.parentFrame)]
        offset = (frame.placement.inverse() * go.placement).homogeneous
        # same URDF, same frame order; fall back to a look-up by name and type
        fid = int(go.parentFrame)
        if fid >= robot.model.nframes or robot.model.frames[fid].name != frame.name:
            fid = int(robot.model.getFrameId(frame.name, frame.type))
        scale = np.ones(3)
        mesh_path = getattr(go, "meshPath", "")
        if mesh_path and Path(mesh_path).is_file():
            geometry, takes_color = _mesh_geometry(g, mesh_path, ghost)
            scale = np.asarray(go.meshScale, dtype=float)
        else:
            shape = _shape_geometry(g, go.geometry)
            if shape is None:
                continue
            geometry, extra = shape
            offset = offset @ extra
            takes_color = True
        if ghost:  # unlit: the collision meshes' shading turns a lit ghost black
            material = g.MeshBasicMaterial(color=color, opacity=opacity, transparent=True)
        elif takes_color:
            material = _material(g, _rgb(np.asarray(go.meshColor)), 1.0)
        else:
            material = None
        parts.append(_Part(f"{k:02d}_{go.name}", fid, offset, geometry, material, scale))
    return parts


def _default_package_dirs() -> list[str]:
    """example-robot-data's ``share`` folder (resolves ``package://example-robot-data/...``)."""
    import importlib.metadata

    try:
        robots = importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots"
        )
    except importlib.metadata.PackageNotFoundError:
        return []
    share = Path(str(robots)).parents[1]
    return [str(share)] if share.is_dir() else []


def _skeleton_segments(robot: Robot, frame: int) -> list[tuple[str, int, int, str]]:
    """(name, from, to, kind) segments: joint -> child joint, last joint -> task frame.

    ``from`` is a joint index; ``kind`` tells whether ``to`` is a joint index (``"joint"``) or a
    frame index (``"frame"``).
    """
    model = robot.model
    segments = [
        (f"link_{model.names[j]}", int(model.parents[j]), j, "joint")
        for j in range(1, model.njoints)
    ]
    segments.append(("link_to_frame", int(model.frames[frame].parentJoint), frame, "frame"))
    return segments


def _segment_matrix(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose (4, 4) and scale (3,) of a unit-height y-axis cylinder spanning points a -> b [m]."""
    d = b - a
    length = float(np.linalg.norm(d))
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    if length > 1e-9:
        y = d / length
        helper = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x = np.cross(y, helper)
        x /= np.linalg.norm(x)
        T[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    return T, np.array([1.0, max(length, 1e-6), 1.0])


class ArmDrawing:
    """How one arm is drawn: meshes attached to frames, or a skeleton from its kinematics.

    Args:
        robot: The arm whose model gives the poses (edited in place for the ghost).
        frame: Task frame index (end of the skeleton).
        ghost: Draw with ``color``/``opacity`` and collision meshes.
        color: Colour of the skeleton and of a ghost's meshes, 0xRRGGBB.
        opacity: Opacity of the skeleton and of a ghost's meshes, 0 (transparent) .. 1 (opaque).
        style: ``"auto"`` (meshes when the URDF has any, else skeleton), ``"meshes"`` or
            ``"skeleton"``.
        radius: Skeleton cylinder radius [m]; joint spheres are 1.6 and the task-frame sphere
            1.2 times as large.

    Attributes:
        parts: The mesh pieces (empty for a skeleton).
        segments: The skeleton's (name, from, to, kind) cylinders (empty when there are meshes).

    Raises:
        InvalidArgument: An unknown ``style``, or ``"meshes"`` for an arm without loadable meshes.
    """

    def __init__(
        self,
        robot: Robot,
        frame: int,
        ghost: bool,
        color: int,
        opacity: float,
        style: str = "auto",
        radius: float = 0.02,
    ) -> None:
        if style not in ("auto", "meshes", "skeleton"):
            raise InvalidArgument("style", f"expected auto, meshes or skeleton, got {style!r}")
        self.robot, self.frame, self.color, self.opacity = robot, frame, color, opacity
        self.radius = radius  # [m]
        self.parts = [] if style == "skeleton" else _mesh_parts(robot, ghost, color, opacity)
        if style == "meshes" and not self.parts:
            raise InvalidArgument("style", f"{robot.name} has no loadable meshes")
        self.segments = _skeleton_segments(robot, frame) if not self.parts else []

    def add_to(self, vis: Any) -> None:
        """Create the drawing's objects under ``vis`` (a meshcat visualizer path).

        A mesh piece is the node ``<name>/mesh`` carrying its static offset and scale, so that
        :meth:`poses` sets only the frame's pose on ``<name>``.
        """
        g = require_meshcat().geometry
        for part in self.parts:
            node = vis[part.name]["mesh"]
            if part.material is None:
                node.set_object(part.geometry)
            else:
                node.set_object(part.geometry, part.material)
            scaled = np.diag([*part.scale, 1.0])
            node.set_transform(part.offset @ scaled)
        if self.segments:
            material = _material(g, self.color, self.opacity)
            for name, *_ in self.segments:
                vis[name].set_object(g.Cylinder(1.0, self.radius), material)
            for j in range(self.robot.model.njoints):
                vis[f"joint_{j:02d}"].set_object(g.Sphere(1.6 * self.radius), material)
            vis["frame"].set_object(g.Sphere(1.2 * self.radius), material)

    def poses(self, q: np.ndarray) -> list[NodePose]:
        """Node poses at ``q``, from the robot's model as it is (not re-read from the URDF).

        Args:
            q: Configuration of the drawn robot (nq,) [rad, m].

        Returns:
            (node name, 4x4 world pose [m], scale (3,) or None) for each node of :meth:`add_to`;
            only skeleton cylinders have a scale (their length [m] on the y axis).
        """
        model, data = self.robot.model, self.robot.data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        out: list[NodePose] = [
            (part.name, data.oMf[part.frame].homogeneous, None) for part in self.parts
        ]
        if self.segments:
            for name, a, b, kind in self.segments:
                start = data.oMi[a].translation
                end = data.oMi[b].translation if kind == "joint" else data.oMf[b].translation
                T, scale = _segment_matrix(start, end)
                out.append((name, T, scale))
            for j in range(model.njoints):
                T = np.eye(4)
                T[:3, 3] = data.oMi[j].translation
                out.append((f"joint_{j:02d}", T, None))
            T = np.eye(4)
            T[:3, 3] = data.oMf[self.frame].translation
            out.append(("frame", T, None))
        return out
