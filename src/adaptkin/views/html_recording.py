"""A finished run recorded into one self-contained HTML file (works offline, no server).

:class:`RecordingWindow` stands in for meshcat's server window: a ``meshcat.Visualizer`` built on
it keeps the scene tree in memory, and :func:`static_html` writes the same page as
``Visualizer.static_html()`` would from a server, with meshcat's viewer JavaScript and every
command inlined. The page holds the run as a meshcat animation
(:func:`~adaptkin.views.run_animation.draw_run`); the viewer's Animations menu replays, pauses and
scrubs it. Over the canvas: the legend, the ghost's error scale and the simulated time
(:mod:`adaptkin.views.scene_overlay`).
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.sim.run_result import RunResult
from adaptkin.views.comparison_scene import ComparisonScene
from adaptkin.views.meshcat_extra import require_meshcat
from adaptkin.views.run_animation import draw_run
from adaptkin.views.scene_overlay import overlay_html

__all__ = ["RecordingWindow", "scene_html", "static_html", "write_html", "write_text"]


class RecordingWindow:
    """A meshcat window that keeps the scene tree in memory (no server, no sockets).

    Pass it as ``meshcat.Visualizer(window=RecordingWindow())``. It stores commands exactly as
    meshcat's server does (``delete`` is ignored) and writes the same self-contained HTML as
    ``Visualizer.static_html()``: the viewer's JavaScript and every command inlined.

    Raises:
        ImportError: meshcat is not installed (callers check with
            :func:`~adaptkin.views.meshcat_extra.require_meshcat` first).
    """

    def __init__(self, overlay: str = "") -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.overlay = overlay

    def send(self, command: Any) -> None:
        """Store one meshcat command (``set_object``, ``set_transform``, ...) in the tree."""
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
        """The page: meshcat's viewer JavaScript and every stored command, base64-inlined."""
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
            'meshcat-pane"));\n' + "".join(chunks) + "</script>\n" + self.overlay
            + "</body></html>\n"
        )  # fmt: skip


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
        nominal: The nominal robot.
        true_robot: The true arm.
        parameters: The estimated parameter set (built on ``nominal``).
        fps: Animation frames per second of simulated time [Hz].
        play: Start the animation when the page opens (else show the pose at ``still_time``;
            the viewer's Animations menu plays it).
        still_time: Time [s] of the pose shown before the animation plays.
        scene_options: Passed to :class:`ComparisonScene` (``ghost_color``, ``style``,
            ``error_scale``, ...).

    Returns:
        The HTML text (meshcat's viewer JavaScript and every command inlined).

    Raises:
        MissingExtra: meshcat is not installed.
    """
    require_meshcat()
    scene = ComparisonScene(nominal, true_robot, parameters, result.frame, **scene_options)
    return scene_html(scene, result, fps, play, still_time)


def scene_html(
    scene: ComparisonScene,
    result: RunResult,
    fps: float = 25.0,
    play: bool = True,
    still_time: float = 0.0,
) -> str:
    """Self-contained HTML of a run drawn in a given scene (:func:`static_html` builds the
    translation model's; :class:`~adaptkin.views.geometric_scene.GeometricScene` is the full
    model's).

    Args:
        scene: The scene (any :class:`ComparisonScene`) whose arms the run moves.
        result: A finished run of the scene's arms (``phi_hat``: what the scene's ghost takes).
        fps, play, still_time: As :func:`static_html`.

    Returns:
        The HTML text.

    Raises:
        MissingExtra: meshcat is not installed.
    """
    meshcat = require_meshcat()
    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    draw_run(vis, scene, result, fps, play, still_time)
    window.overlay = overlay_html(
        scene.legend(), float(result.t[0]), still_time, play, scene.error_scale
    )
    return str(vis.static_html())


def write_text(html: str, path: str | Path) -> Path:
    """Write a page to ``path`` (UTF-8, folders created); returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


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
    """Write :func:`static_html` to ``path`` (UTF-8, folders created).

    Args:
        result, nominal, true_robot, parameters: As :func:`static_html`.
        path: The HTML file to write.
        fps, play, still_time, scene_options: As :func:`static_html`.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        MissingExtra: meshcat is not installed (raised before anything is written).
    """
    html = static_html(
        result, nominal, true_robot, parameters, fps, play, still_time, **scene_options
    )
    return write_text(html, path)
