"""Meshcat views of the true arm and its current estimate, live or recorded into static HTML.

The scene (node paths under ``/meshcat/adaptkin``):

- ``true``: the true arm at the measured configuration ``q(t)``, with its own visual meshes
  (DAE keep their own materials) or, for an arm without meshes, links drawn from the
  kinematics in grey;
- ``estimate``: the *estimated* arm ``parameters.apply(nominal, phi_hat(t))`` at the same ``q(t)``,
  as a translucent orange ghost. Its meshes are the URDF's collision meshes (STL) or any mesh
  loaded through trimesh and sent as triangles, so that the colour and opacity apply (DAE visuals
  ignore colour overrides); an arm without meshes gets the kinematic drawing: a cylinder between
  consecutive joint origins and from the last joint to the task frame, a sphere at each joint.
  The cylinders' lengths follow ``phi_hat``, so a wrong link length is visible;
- ``paths/desired`` (green) and ``paths/measured`` (blue): end-effector paths, with a marker at
  the current point of each. Desired positions are given on the task axes only; the other
  coordinates of the desired path are taken from the measured position.

Frames: the world frame is the URDF root link's frame (Meshcat's z is up). Units: metres.

Meshcat is an optional extra (``pip install 'adaptkin[viewer]'``); this module imports it only
when a view is asked for and raises :class:`~adaptkin.exceptions.MissingExtra` without it.
``captureImage()`` is never called (it hangs on the live server), and the camera is placed with
``set_property`` on ``/Cameras/default/rotated/<object>`` (pin 4.1's camera helpers raise with
meshcat 0.3.2).
"""

from __future__ import annotations

import base64
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, MissingExtra
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.sim.run_result import RunResult

#: Ghost (estimated arm) colour, 0xRRGGBB: a saturated orange, easy to tell from the grey true arm.
GHOST_COLOR = 0xFF7F0E
#: Ghost opacity (0 transparent .. 1 opaque).
GHOST_OPACITY = 0.45
TRUE_COLOR = 0x7F7F7F
DESIRED_COLOR = 0x2CA02C
MEASURED_COLOR = 0x1F77B4
ROOT = "adaptkin"
_AXES = {"x": 0, "y": 1, "z": 2}


def require_meshcat() -> Any:
    """Import and return the ``meshcat`` module.

    Raises:
        MissingExtra: meshcat is not installed (the ``viewer`` extra).
    """
    try:
        import meshcat
        import meshcat.geometry  # noqa: F401
    except ImportError as error:
        raise MissingExtra("The Meshcat viewer", "viewer", "meshcat") from error
    return meshcat


# --------------------------------------------------------------------------- geometry
@dataclass
class _Part:
    """One rigid piece of an arm drawing attached to a frame.

    Attributes:
        name: Node name (unique within the arm).
        frame: Frame index in the drawn robot's model.
        offset: Placement of the piece in the frame (4, 4).
        geometry: meshcat geometry; ``material``: meshcat material (None: the mesh's own).
        scale: Static scale of the mesh (3,).
    """

    name: str
    frame: int
    offset: np.ndarray
    geometry: Any
    material: Any
    scale: np.ndarray


def _material(g: Any, color: int, opacity: float) -> Any:
    if opacity < 1.0:
        return g.MeshLambertMaterial(color=color, opacity=opacity, transparent=True)
    return g.MeshLambertMaterial(color=color)


def _rgb(rgba: np.ndarray) -> int:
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
    """meshcat geometry and extra placement for a coal primitive (z-axis cylinders)."""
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

    Returns an empty list when the URDF has no geometry or it cannot be loaded.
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
        if ghost:
            material = _material(g, color, opacity)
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

    ``kind`` tells whether ``to`` is a joint index (``"joint"``) or a frame index (``"frame"``).
    """
    model = robot.model
    segments = [
        (f"link_{model.names[j]}", int(model.parents[j]), j, "joint")
        for j in range(1, model.njoints)
    ]
    segments.append(("link_to_frame", int(model.frames[frame].parentJoint), frame, "frame"))
    return segments


def _segment_matrix(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose (4, 4) and scale (3,) of a unit-height y-axis cylinder spanning points a -> b."""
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
        style: ``"auto"`` (meshes when the URDF has any, else skeleton), ``"meshes"`` or
            ``"skeleton"``.
        radius: Skeleton cylinder radius [m].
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
        """Create the drawing's objects under ``vis`` (a meshcat visualizer path)."""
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

    def poses(self, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray | None]]:
        """Node poses at ``q`` as (name, 4x4 world pose, scale or None); uses the model as is."""
        model, data = self.robot.model, self.robot.data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        out: list[tuple[str, np.ndarray, np.ndarray | None]] = [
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


class ComparisonScene:
    """The true arm and the estimated ghost at the same configuration, plus end-effector paths.

    Args:
        nominal: Nominal robot (structure and ``phi_0``); its copy is the ghost.
        true_robot: The true arm.
        parameters: The estimated parameters (built on ``nominal``).
        frame: Task frame name.
        ghost_color: 0xRRGGBB. ghost_opacity: 0..1.
        style: ``"auto"``, ``"meshes"`` or ``"skeleton"`` (see :class:`ArmDrawing`).
    """

    def __init__(
        self,
        nominal: Robot,
        true_robot: Robot,
        parameters: ParameterSet,
        frame: str,
        ghost_color: int = GHOST_COLOR,
        ghost_opacity: float = GHOST_OPACITY,
        style: str = "auto",
    ) -> None:
        self.parameters = parameters
        self.true_robot = true_robot.copy()
        self.estimate = nominal.copy()
        self.true_frame = self.true_robot.frame_id(frame)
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
        """The scene of an :class:`~adaptkin.sim.experiment.Experiment`."""
        return cls(
            experiment.nominal,
            experiment.true_robot,
            experiment.parameters,
            experiment.task.frame,
            **kwargs,
        )

    def add_to(self, vis: Any) -> None:
        """Create all objects under ``vis[ROOT]``."""
        g = require_meshcat().geometry
        root = vis[ROOT]
        self.true_arm.add_to(root["true"])
        self.ghost.add_to(root["estimate"])
        for name, color in (("desired", DESIRED_COLOR), ("measured", MEASURED_COLOR)):
            root["markers"][name].set_object(g.Sphere(0.025), g.MeshLambertMaterial(color=color))

    def set_paths(self, vis: Any, desired: np.ndarray, measured: np.ndarray) -> None:
        """Draw the desired and measured end-effector paths, (K, 3) world points [m]."""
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
    ) -> list[tuple[str, np.ndarray, np.ndarray | None]]:
        """Every animated node's (path, pose, scale) at ``q`` with the estimate ``phi_hat``."""
        self.parameters.write(self.estimate.model, phi_hat)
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

    def tip(self, q: np.ndarray) -> np.ndarray:
        """World position [m] of the true arm's task frame at ``q`` (3,)."""
        return self.true_robot.frame_position(q, self.true_frame)

    def apply(self, vis: Any, poses: list[tuple[str, np.ndarray, np.ndarray | None]]) -> None:
        """Send poses to a (live) visualizer."""
        root = vis[ROOT]
        for path, T, scale in poses:
            root[path].set_transform(T if scale is None else T @ np.diag([*scale, 1.0]))

    def frame_camera(self, vis: Any, points: np.ndarray) -> None:
        """Frame the points (N, 3) [m]: from above for a flat scene, obliquely otherwise.

        Meshcat 0.3.2's orbit controls always look at the world origin, so the scene (the
        ``adaptkin`` node, the grid and the axes) is shifted by ``-center`` instead of moving the
        camera's target.
        """
        center, extent = _bounds(points)
        distance = max(1.1 * extent, 0.6)
        flat = np.ptp(points[:, 2]) < 0.05 * max(extent, 1e-3)
        if flat:  # planar arm in the xy plane: look down, slightly tilted
            offset = distance * np.array([0.0, -0.01, 1.0])
        else:
            offset = distance * np.array([1.0, 0.75, 0.45])
        shift = pin.SE3(np.eye(3), -center).homogeneous
        vis[ROOT].set_transform(shift)
        vis["/Axes"].set_property("visible", False)
        # the camera object lives in three.js axes (y up): world (x, y, z) -> (x, z, -y)
        position = [float(offset[0]), float(offset[2]), float(-offset[1])]
        vis["/Cameras/default/rotated/<object>"].set_property("position", position)


def _bounds(points: np.ndarray) -> tuple[np.ndarray, float]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    return 0.5 * (lo + hi), float(np.max(hi - lo))


# --------------------------------------------------------------------------- result paths
def _frames(result: RunResult, fps: float) -> np.ndarray:
    """Sample indices at ``fps`` frames per second of simulated time (first and last kept)."""
    if fps <= 0:
        raise InvalidArgument("fps", f"must be > 0, got {fps}")
    times = np.arange(result.t[0], result.t[-1] + 0.5 / fps, 1.0 / fps)
    idx = np.unique(np.clip(np.searchsorted(result.t, times - 1e-12), 0, len(result.t) - 1))
    if idx[-1] != len(result.t) - 1:
        idx = np.append(idx, len(result.t) - 1)
    return idx


def _paths(scene: ComparisonScene, result: RunResult, idx: np.ndarray) -> tuple[Any, Any]:
    """Measured tip positions (3D, from the true arm) and desired ones at samples ``idx``."""
    measured = np.array([scene.tip(result.q[k]) for k in idx])
    desired = measured.copy()
    axes = result.axes or ["x", "y", "z"][: result.x_desired.shape[1]]
    for column, axis in enumerate(axes):
        if axis in _AXES:  # orientation axes (rx, ry, rz) have no point on the path
            desired[:, _AXES[axis]] = result.x_desired[idx, column]
    return desired, measured


# --------------------------------------------------------------------------- recording
class _RecordingWindow:
    """A meshcat window that keeps the scene tree in memory (no server, no sockets).

    It stores commands exactly as meshcat's server does and writes the same self-contained
    HTML as ``Visualizer.static_html()``: the viewer's JavaScript and every command inlined.
    """

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command: Any) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        path = [p for p in data["path"].split("/") if p]
        node = find_node(self.tree, path)
        packed = umsgpack.packb(data)
        if data["type"] == "set_transform":
            node.transform = packed
        elif data["type"] == "set_object":
            node.object, node.properties = packed, []
        elif data["type"] == "set_property":
            node.properties.append(packed)
        elif data["type"] == "set_animation":
            node.animation = packed

    def get_scene(self) -> str:
        import meshcat
        from meshcat.servers.tree import walk

        chunks = []
        for node in walk(self.tree):
            for blob in (node.object, *node.properties, node.transform, node.animation):
                if blob is not None:
                    chunks.append(
                        'fetch("data:application/octet-binary;base64,'
                        + base64.b64encode(blob).decode("ascii")
                        + '").then(r => r.arrayBuffer())'
                        ".then(b => viewer.handle_command_bytearray(new Uint8Array(b)));\n"
                    )
        js = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
        return (
            "<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>adaptkin</title>"
            "<style>body {margin: 0;} #meshcat-pane {width: 100vw; height: 100vh; "
            'overflow: hidden;}</style></head><body><div id="meshcat-pane"></div>\n<script>'
            + js.read_text(encoding="utf-8")
            + '</script>\n<script>\nvar viewer = new MeshCat.Viewer(document.getElementById("'
            'meshcat-pane"));\n' + "".join(chunks) + "</script></body></html>\n"
        )


def animation(scene: ComparisonScene, result: RunResult, fps: float = 25.0) -> Any:
    """The run as a meshcat animation: both arms, the ghost's geometry following ``phi_hat``.

    One frame per ``1 / fps`` [s] of simulated time.
    """
    meshcat = require_meshcat()
    from meshcat.animation import AnimationClip, AnimationTrack

    idx = _frames(result, fps)
    desired, _ = _paths(scene, result, idx)
    tracks: dict[str, dict[str, list]] = {}
    for frame, k in enumerate(idx):
        for path, T, scale in scene.poses(result.q[k], result.phi_hat[k], desired[frame]):
            entry = tracks.setdefault(path, {"position": [], "quaternion": [], "scale": []})
            entry["position"].append(T[:3, 3].tolist())
            entry["quaternion"].append(pin.Quaternion(T[:3, :3]).coeffs().tolist())
            if scale is not None:
                entry["scale"].append(scale.tolist())
    anim = meshcat.animation.Animation(default_framerate=fps)
    frames = list(range(len(idx)))
    base = meshcat.path.Path(("meshcat", ROOT))
    for path, entry in tracks.items():
        clip = AnimationClip(fps=fps)
        clip.tracks["position"] = AnimationTrack("position", "vector3", frames, entry["position"])
        clip.tracks["quaternion"] = AnimationTrack(
            "quaternion", "quaternion", frames, entry["quaternion"]
        )
        if entry["scale"]:
            clip.tracks["scale"] = AnimationTrack("scale", "vector3", frames, entry["scale"])
        node = base
        for part in path.split("/"):
            node = node.append(part)
        anim.clips[node] = clip
    return anim


def _build(
    vis: Any,
    scene: ComparisonScene,
    result: RunResult,
    fps: float,
    play: bool = True,
    still_time: float = 0.0,
) -> None:
    """Objects, paths, camera, the pose at ``still_time`` [s] and the animation."""
    idx = _frames(result, fps)
    scene.add_to(vis)
    dense = _frames(result, max(fps, 100.0))
    desired, measured = _paths(scene, result, dense)
    scene.set_paths(vis, desired, measured)
    k = result.at(still_time)
    scene.apply(
        vis, scene.poses(result.q[k], result.phi_hat[k], desired[np.argmin(np.abs(dense - k))])
    )
    scene.frame_camera(vis, np.vstack([desired, measured, _joint_points(scene, result, idx)]))
    vis.set_animation(animation(scene, result, fps), play=play, repetitions=1)


def _joint_points(scene: ComparisonScene, result: RunResult, idx: np.ndarray) -> np.ndarray:
    robot = scene.true_robot
    points = [np.zeros(3)]
    for k in idx[:: max(1, len(idx) // 20)]:
        pin.forwardKinematics(robot.model, robot.data, result.q[k])
        points.extend(robot.data.oMi[j].translation.copy() for j in range(robot.model.njoints))
    return np.array(points)


def static_html(
    result: RunResult,
    nominal: Robot,
    true_robot: Robot,
    parameters: ParameterSet,
    fps: float = 25.0,
    play: bool = True,
    still_time: float = 0.0,
    **scene_options: Any,
) -> str:
    """Self-contained HTML (works offline) with the whole run as a meshcat animation.

    Args:
        result: A finished run of ``nominal`` against ``true_robot``.
        nominal: The nominal robot; true_robot: the true arm; parameters: the estimated set.
        fps: Animation frames per second of simulated time [Hz].
        play: Start the animation when the page opens (else show the pose at ``still_time``;
            the viewer's Animations menu plays it).
        still_time: Time [s] of the pose shown before the animation plays.
        scene_options: Passed to :class:`ComparisonScene` (``ghost_color``, ``style``, ...).

    Returns:
        The HTML text (meshcat's viewer JavaScript and every command inlined).
    """
    meshcat = require_meshcat()
    scene = ComparisonScene(nominal, true_robot, parameters, result.frame, **scene_options)
    vis = meshcat.Visualizer(window=_RecordingWindow())
    _build(vis, scene, result, fps, play, still_time)
    return vis.static_html()


def write_html(
    result: RunResult,
    nominal: Robot,
    true_robot: Robot,
    parameters: ParameterSet,
    path: str | Path,
    fps: float = 25.0,
    play: bool = True,
    still_time: float = 0.0,
    **scene_options: Any,
) -> Path:
    """Write :func:`static_html` to ``path`` (folders created); returns the path."""
    html = static_html(
        result, nominal, true_robot, parameters, fps, play, still_time, **scene_options
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


def show(
    result: RunResult,
    nominal: Robot,
    true_robot: Robot,
    parameters: ParameterSet,
    visualizer: Any = None,
    fps: float = 25.0,
    **scene_options: Any,
) -> Any:
    """Show a finished run on a live Meshcat server (started if ``visualizer`` is None).

    Returns:
        The ``meshcat.Visualizer``; open ``visualizer.url()`` in a browser. The server lives as
        long as the Python process.
    """
    meshcat = require_meshcat()
    vis = meshcat.Visualizer() if visualizer is None else visualizer
    scene = ComparisonScene(nominal, true_robot, parameters, result.frame, **scene_options)
    vis[ROOT].delete()
    _build(vis, scene, result, fps)
    return vis


class LiveView:
    """Update a live Meshcat scene during :meth:`Experiment.run` (pass it as ``callback``).

    Every ``1 / rate`` [s] of simulated time it sends both arms' poses and redraws the measured
    path; the other control steps only compare a time. With ``speed`` set, it sleeps so that
    simulated time runs at most ``speed`` times wall-clock time (watchable; the simulated
    dynamics are unchanged).

    Args:
        experiment: The experiment to be run.
        visualizer: A ``meshcat.Visualizer``; None starts a server (127.0.0.1:7000 or the next
            free port).
        rate: Scene updates per second of simulated time [Hz].
        speed: Simulated seconds per wall-clock second; None or 0 for as fast as possible.
    """

    def __init__(
        self,
        experiment: Any,
        visualizer: Any = None,
        rate: float = 25.0,
        speed: float | None = 1.0,
        **scene_options: Any,
    ) -> None:
        meshcat = require_meshcat()
        if rate <= 0:
            raise InvalidArgument("rate", f"must be > 0 Hz, got {rate}")
        self.vis = meshcat.Visualizer() if visualizer is None else visualizer
        self.scene = ComparisonScene.from_experiment(experiment, **scene_options)
        self.period, self.speed = 1.0 / rate, speed
        self.vis[ROOT].delete()
        self.scene.add_to(self.vis)
        times = np.arange(0.0, experiment.duration, 0.01)
        task_axes = experiment.task.axes
        self.axes = [_AXES[a] for a in task_axes if a in _AXES]  # position rows only
        self._columns = [k for k, a in enumerate(task_axes) if a in _AXES]
        q0 = experiment.task.configuration(experiment.q0)
        start = self.scene.tip(q0)
        desired = np.repeat(start[None, :], len(times), axis=0)
        desired[:, self.axes] = np.array(
            [experiment.trajectory.sample(t)[0][self._columns] for t in times]
        )
        self.desired_path = desired
        self.measured: list[np.ndarray] = []
        self.scene.set_paths(self.vis, desired, desired[:1])
        self.scene.frame_camera(self.vis, np.vstack([desired, _reach(self.scene, q0)]))
        self.trajectory = experiment.trajectory
        self._next = 0.0
        self._wall0: float | None = None

    def url(self) -> str:
        """The viewer's web address."""
        return str(self.vis.url())

    def __call__(self, t: float, q: np.ndarray, phi_hat: np.ndarray) -> None:
        if t + 1e-12 < self._next:
            return
        self._next = t + self.period
        if self.speed:
            now = time.perf_counter()
            if self._wall0 is None:
                self._wall0 = now - t / self.speed
            lag = self._wall0 + t / self.speed - now
            if lag > 0:
                time.sleep(lag)
        desired = self.scene.tip(q)
        desired[self.axes] = self.trajectory.sample(t)[0][self._columns]
        self.measured.append(self.scene.tip(q))
        self.scene.apply(self.vis, self.scene.poses(q, np.array(phi_hat), desired))
        if len(self.measured) >= 2:
            self.scene.set_paths(self.vis, self.desired_path, np.array(self.measured))

    def finish(self, result: RunResult, fps: float = 25.0) -> None:
        """Replace the live scene with the recorded run (replayable from the viewer's menu)."""
        self.vis[ROOT].delete()
        _build(self.vis, self.scene, result, fps, play=False)


def _reach(scene: ComparisonScene, q: np.ndarray) -> np.ndarray:
    robot = scene.true_robot
    pin.forwardKinematics(robot.model, robot.data, q)
    reach = max(
        float(np.linalg.norm(robot.data.oMi[j].translation)) for j in range(1, robot.model.njoints)
    )
    tip = scene.tip(q)
    reach = max(reach, float(np.linalg.norm(tip)))
    return np.array([[reach, reach, 0.0], [-reach, -reach, 0.0], [0.0, 0.0, 0.0], tip])


# --------------------------------------------------------------------------- browser
BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")


def find_browser() -> str | None:
    """Path of a Chromium that can take headless screenshots, or None."""
    import shutil

    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(
    html_path: str | Path,
    png_path: str | Path,
    size: tuple[int, int] = (1000, 800),
    wait_ms: int = 15000,
    browser: str | None = None,
) -> Path:
    """Render an HTML file in headless Chromium (software WebGL) and save a PNG.

    ``wait_ms`` is Chromium's *virtual* time budget [ms]: the page's timers and animation run
    that long before the shot, in much less wall-clock time.

    Raises:
        MissingExtra: No Chromium found (Debian: ``apt-get install chromium-headless-shell``).
        AdaptkinError: The browser failed or wrote no image.
    """
    import subprocess
    import tempfile

    from adaptkin.exceptions import AdaptkinError

    exe = browser or find_browser()
    if exe is None:
        raise MissingExtra("Screenshots", "viewer", "chromium-headless-shell (a system package)")
    html_path, png_path = Path(html_path).resolve(), Path(png_path).resolve()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as profile:
        command = [
            exe,
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--no-first-run",
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={wait_ms}",
            f"--screenshot={png_path}",
            html_path.as_uri(),
        ]
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    if done.returncode != 0 or not png_path.is_file():
        raise AdaptkinError(f"{exe} failed ({done.returncode}): {done.stderr[-500:]}")
    return png_path


__all__ = [
    "GHOST_COLOR",
    "GHOST_OPACITY",
    "ArmDrawing",
    "ComparisonScene",
    "LiveView",
    "animation",
    "find_browser",
    "require_meshcat",
    "screenshot",
    "show",
    "static_html",
    "write_html",
]
