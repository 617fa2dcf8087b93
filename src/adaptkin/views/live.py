"""Live Meshcat views: during a run (:class:`LiveView`) or of a finished run (:func:`show`).

A ``meshcat.Visualizer()`` started here serves at 127.0.0.1:7000 (or the next free port) for as
long as the Python process lives; open its ``url()`` in a browser. Never call meshcat's
``captureImage()`` on it: it hangs (use :func:`~adaptkin.views.headless_browser.screenshot` on the
static HTML instead).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.sim.run_result import RunResult
from adaptkin.views.comparison_scene import POSITION_AXES, ROOT, ComparisonScene
from adaptkin.views.meshcat_extra import require_meshcat
from adaptkin.views.run_animation import draw_run

__all__ = ["LiveView", "show"]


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

    Args:
        result: A finished run of ``nominal`` against ``true_robot``.
        nominal: The nominal robot.
        true_robot: The true arm.
        parameters: The estimated parameter set (built on ``nominal``).
        visualizer: A ``meshcat.Visualizer`` (its ``adaptkin`` node is replaced); None starts one.
        fps: Animation frames per second of simulated time [Hz].
        scene_options: Passed to :class:`ComparisonScene` (``ghost_color``, ``style``, ...).

    Returns:
        The ``meshcat.Visualizer``; open ``visualizer.url()`` in a browser. The server lives as
        long as the Python process.

    Raises:
        MissingExtra: meshcat is not installed.
    """
    meshcat = require_meshcat()
    vis = meshcat.Visualizer() if visualizer is None else visualizer
    scene = ComparisonScene(nominal, true_robot, parameters, result.frame, **scene_options)
    vis[ROOT].delete()
    draw_run(vis, scene, result, fps)
    return vis


class LiveView:
    """Update a live Meshcat scene during :meth:`Experiment.run` (pass it as ``callback``).

    Every ``1 / rate`` [s] of simulated time it sends both arms' poses and redraws the measured
    path; the other control steps only compare a time. With ``speed`` set, it sleeps so that
    simulated time runs at most ``speed`` times wall-clock time (watchable; the simulated
    dynamics are unchanged). The desired path is drawn in full at construction, sampled every
    0.01 s of the experiment's duration.

    Args:
        experiment: The experiment to be run: an :class:`~adaptkin.sim.experiment.Experiment`
            (the translation model's :class:`ComparisonScene`) or a
            :class:`~adaptkin.sim.geometric_experiment.GeometricExperiment` (the full model's
            :class:`~adaptkin.views.geometric_scene.GeometricScene`; its ``run(callback=...)``
            calls the view with ``theta_hat``).
        visualizer: A ``meshcat.Visualizer``; None starts a server (127.0.0.1:7000 or the next
            free port).
        rate: Scene updates per second of simulated time [Hz].
        speed: Simulated seconds per wall-clock second; None or 0 for as fast as possible.
        scene_options: Passed to :class:`ComparisonScene` (``ghost_color``, ``style``, ...).

    Attributes:
        vis: The visualizer.
        scene: The scene drawn on it.
        desired_path: The desired end-effector path (K, 3) [m], world frame.
        measured: The measured end-effector positions sent so far, each (3,) [m].

    Raises:
        MissingExtra: meshcat is not installed.
        InvalidArgument: ``rate`` is not positive.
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
        self.period, self.speed = 1.0 / rate, speed
        times = np.arange(0.0, experiment.duration, 0.01)
        task_axes = experiment.task.axes
        self.axes = [POSITION_AXES[a] for a in task_axes if a in POSITION_AXES]  # position rows
        self._columns = [k for k, a in enumerate(task_axes) if a in POSITION_AXES]
        from adaptkin.sim.geometric_experiment import GeometricExperiment

        if isinstance(experiment, GeometricExperiment):  # the full model (its kernels, lazily)
            from adaptkin.views.geometric_scene import GeometricScene

            self.scene: ComparisonScene = GeometricScene.from_experiment(
                experiment, **scene_options
            )
            self._desired: Any = _GeometricDesired(experiment)
            q0 = experiment.task.configuration(experiment.excitation.joint_sample(0.0)[0])
            targets = self._desired.many(times)
        else:
            self.scene = ComparisonScene.from_experiment(experiment, **scene_options)
            self._desired = lambda t: experiment.trajectory.sample(t)[0]
            q0 = experiment.task.configuration(experiment.q0)
            targets = np.array([self._desired(t) for t in times]).reshape(len(times), -1)
        self.vis[ROOT].delete()
        self.scene.add_to(self.vis)
        start = self.scene.tip(q0)
        desired = np.repeat(start[None, :], len(times), axis=0)
        desired[:, self.axes] = targets[:, self._columns]
        self.desired_path = desired
        self.measured: list[np.ndarray] = []
        self.scene.set_paths(self.vis, desired, desired[:1])
        self.scene.frame_camera(self.vis, np.vstack([desired, _reach(self.scene, q0)]))
        self._next = 0.0
        self._wall0: float | None = None

    def url(self) -> str:
        """The viewer's web address."""
        return str(self.vis.url())

    def __call__(self, t: float, q: np.ndarray, phi_hat: np.ndarray) -> None:
        """Send the scene at a control step, unless the last update is less than a period old.

        Args:
            t: Simulated time [s].
            q: Measured configuration (nq,) [rad, m].
            phi_hat: Current estimate [m] (the full model's ``theta_hat`` [m, rad]).
        """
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
        desired[self.axes] = np.asarray(self._desired(t))[self._columns]
        self.measured.append(self.scene.tip(q))
        self.scene.apply(self.vis, self.scene.poses(q, np.array(phi_hat), desired))
        if len(self.measured) >= 2:
            self.scene.set_paths(self.vis, self.desired_path, np.array(self.measured))

    def finish(self, result: RunResult, fps: float = 25.0) -> None:
        """Replace the live scene with the recorded run (replayable from the viewer's menu).

        Args:
            result: The run this view watched.
            fps: Animation frames per second of simulated time [Hz].
        """
        self.vis[ROOT].delete()
        draw_run(self.vis, self.scene, result, fps, play=False)


def _reach(scene: ComparisonScene, q: np.ndarray) -> np.ndarray:
    """Points (4, 3) [m], world frame, that bound the arm's reach around the base at ``q``.

    With ``r`` the largest distance [m] of a joint origin or of the task frame from the world
    origin: ``(r, r, 0)``, ``(-r, -r, 0)``, the origin, and the task frame's position.
    """
    reach = max(float(np.linalg.norm(point)) for point in scene.joint_points(q)[1:])
    tip = scene.tip(q)
    reach = max(reach, float(np.linalg.norm(tip)))
    return np.array([[reach, reach, 0.0], [-reach, -reach, 0.0], [0.0, 0.0, 0.0], tip])


class _GeometricDesired:
    """The task vector a full-model run tracks at time ``t``: the excitation ``q_exc(t)``
    through the model at the experiment's ``planned_theta`` (its initial estimate,
    :mod:`adaptkin.sim.geometric_experiment`); orientation rows 0."""

    def __init__(self, experiment: Any) -> None:
        self.planned = experiment.geometry.linearize(experiment.planned_theta)
        self.task, self.excitation = experiment.task, experiment.excitation
        self.rows = [r if r < 3 else None for r in experiment.task.rows]

    def many(self, times: np.ndarray) -> np.ndarray:
        """The task vectors (K, m) at the times (K,) [s]."""
        q = np.array([self.task.configuration(self.excitation.joint_sample(float(t))[0])
                      for t in times]).reshape(len(times), -1)  # fmt: skip
        x = self.planned.evaluate_many(q)[0] if len(q) else np.zeros((0, 3))
        return np.array([[0.0 if r is None else x[k, r] for r in self.rows]
                         for k in range(len(q))]).reshape(len(q), len(self.rows))  # fmt: skip

    def __call__(self, t: float) -> np.ndarray:
        """The task vector (m,) at ``t`` [s]."""
        return self.many(np.array([t]))[0]
