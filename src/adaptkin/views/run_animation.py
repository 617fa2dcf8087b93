"""A finished run drawn in a :class:`~adaptkin.views.comparison_scene.ComparisonScene`.

:func:`draw_run` builds the whole scene of a :class:`~adaptkin.sim.run_result.RunResult` on any
meshcat visualizer, live or recording: both arms, the end-effector paths, the camera, a still
pose and :func:`animation`, in which both arms move and the ghost's geometry follows
``phi_hat(t)`` frame by frame. Frames are sampled on the run's own time grid
(:func:`frame_indices`); no pose is interpolated.

Frames: world frame, the URDF root link's (z up). Units: metres, seconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.run_result import RunResult
from adaptkin.views.comparison_scene import POSITION_AXES, ROOT, ComparisonScene
from adaptkin.views.meshcat_extra import require_meshcat

__all__ = ["animation", "draw_run", "end_effector_paths", "frame_indices"]


def frame_indices(result: RunResult, fps: float) -> np.ndarray:
    """Sample indices at ``fps`` frames per second of simulated time (first and last kept).

    Args:
        result: A finished run.
        fps: Frames per second of simulated time [Hz].

    Returns:
        Increasing indices into the run's samples (int array); each is the first sample at or
        after its frame time.

    Raises:
        InvalidArgument: ``fps`` is not positive.
    """
    if fps <= 0:
        raise InvalidArgument("fps", f"must be > 0, got {fps}")
    times = np.arange(result.t[0], result.t[-1] + 0.5 / fps, 1.0 / fps)
    idx = np.unique(np.clip(np.searchsorted(result.t, times - 1e-12), 0, len(result.t) - 1))
    if idx[-1] != len(result.t) - 1:
        idx = np.append(idx, len(result.t) - 1)
    return idx


def end_effector_paths(
    scene: ComparisonScene, result: RunResult, idx: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Desired and measured end-effector positions at the samples ``idx``.

    Args:
        scene: Gives the true arm, whose task frame is the measured point.
        result: A finished run.
        idx: Sample indices (K,).

    Returns:
        ``(desired, measured)``, each (K, 3) [m] in the world frame. The desired path takes the
        run's desired values on its position task axes and the measured coordinates elsewhere
        (orientation axes have no point on the path).
    """
    measured = np.array([scene.tip(result.q[k]) for k in idx])
    desired = measured.copy()
    axes = result.axes or ["x", "y", "z"][: result.x_desired.shape[1]]
    for column, axis in enumerate(axes):
        if axis in POSITION_AXES:  # orientation axes (rx, ry, rz) have no point on the path
            desired[:, POSITION_AXES[axis]] = result.x_desired[idx, column]
    return desired, measured


def animation(scene: ComparisonScene, result: RunResult, fps: float = 25.0) -> Any:
    """The run as a meshcat animation: both arms, the ghost's geometry following ``phi_hat``.

    Args:
        scene: The scene whose nodes are animated (its ghost model is edited on the way).
        result: A finished run.
        fps: One frame per ``1 / fps`` [s] of simulated time [Hz].

    Returns:
        A ``meshcat.animation.Animation`` with a position, quaternion and (skeleton cylinders)
        scale track per node under ``/meshcat/adaptkin``.

    Raises:
        MissingExtra: meshcat is not installed.
    """
    meshcat = require_meshcat()
    from meshcat.animation import AnimationClip, AnimationTrack

    idx = frame_indices(result, fps)
    desired, _ = end_effector_paths(scene, result, idx)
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


def draw_run(
    vis: Any,
    scene: ComparisonScene,
    result: RunResult,
    fps: float,
    play: bool = True,
    still_time: float = 0.0,
) -> None:
    """Draw a finished run on ``vis``: objects, paths, camera, a still pose and the animation.

    Args:
        vis: A meshcat visualizer (live, or on a recording window).
        scene: The scene to draw.
        result: A finished run of the scene's arms.
        fps: Animation frames per second of simulated time [Hz]; the paths are sampled at
            ``max(fps, 100)`` [Hz].
        play: Start the animation at once (else the viewer's Animations menu plays it).
        still_time: Time [s] of the pose shown before the animation plays.
    """
    idx = frame_indices(result, fps)
    if scene.reference is None:
        scene.reference = np.asarray(result.phi_true, dtype=float)
    scene.add_to(vis)
    dense = frame_indices(result, max(fps, 100.0))
    desired, measured = end_effector_paths(scene, result, dense)
    scene.set_paths(vis, desired, measured)
    k = result.at(still_time)
    scene.apply(
        vis, scene.poses(result.q[k], result.phi_hat[k], desired[np.argmin(np.abs(dense - k))])
    )
    scene.frame_camera(vis, np.vstack([desired, measured, _joint_points(scene, result, idx)]))
    vis.set_animation(animation(scene, result, fps), play=play, repetitions=1)


def _joint_points(scene: ComparisonScene, result: RunResult, idx: np.ndarray) -> np.ndarray:
    """The world origin and the true arm's joint origins at every ``len(idx) // 20``-th sample.

    Returns:
        Points (N, 3) [m], world frame, for :meth:`ComparisonScene.frame_camera`.
    """
    points = [np.zeros(3)]
    for k in idx[:: max(1, len(idx) // 20)]:
        points.extend(scene.joint_points(result.q[k]))
    return np.array(points)
