r"""Simulated measurement logs: what a tracker would record on a (simulated) true arm.

:func:`simulate_log` samples a joint-space excitation at irregular times, computes the true arm's
task-frame position, and corrupts it like a real sensor: Gaussian noise, dropped samples (written
as missing measurements) and a few outliers (tracker glitches). Everything is seeded.

The excitation is a multi-sine per joint,
``q_j(t) = q0_j + sum_k A_j / n_k sin(2 pi f_k (1 + 0.37 j) t + p_jk)`` [rad], slow enough for a
tracker and wide enough to excite every joint's parameters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task


@dataclass(frozen=True)
class SensorModel:
    """How the simulated sensor corrupts the true positions.

    Attributes:
        noise_std: Gaussian noise per axis [m].
        dropout: Fraction of samples without a measurement.
        outliers: Number of glitches.
        outlier_size: Glitch magnitude [m] (uniform between 1x and 3x, random direction).
        outlier_length: Samples per glitch.
    """

    noise_std: float = 1e-4
    dropout: float = 0.05
    outliers: int = 5
    outlier_size: float = 0.01
    outlier_length: int = 2


def excitation(
    times: np.ndarray,
    q0: np.ndarray,
    amplitude: float | Sequence[float],
    frequencies: Sequence[float] = (0.05, 0.13, 0.31),
    seed: int = 0,
) -> np.ndarray:
    """Joint positions (K, n) [rad] of the multi-sine excitation at ``times`` [s]."""
    q0 = np.asarray(q0, dtype=float)
    n = q0.size
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n,))
    rng = np.random.default_rng(seed)
    freqs = np.array([[f * (1.0 + 0.37 * j) for f in frequencies] for j in range(n)])
    phases = rng.uniform(0, 2 * np.pi, size=freqs.shape)
    arg = 2 * np.pi * freqs[None, :, :] * times[:, None, None] + phases[None]
    return q0[None, :] + (amp[:, None] / len(frequencies) * np.sin(arg)).sum(axis=2)


def jittered_times(duration: float, rate: float, jitter: float = 0.2, seed: int = 0) -> np.ndarray:
    """Sample times [s] at ``rate`` [Hz], each interval scaled by ``U(1 - jitter, 1 + jitter)``."""
    if not (duration > 0 and rate > 0 and 0 <= jitter < 1):
        raise InvalidArgument("duration", "need duration > 0, rate > 0, 0 <= jitter < 1")
    rng = np.random.default_rng(seed)
    steps = int(duration * rate)
    dt = rng.uniform(1 - jitter, 1 + jitter, size=steps) / rate
    return np.concatenate([[0.0], np.cumsum(dt)])


def simulate_log(
    true_robot: Robot,
    task: Task,
    times: np.ndarray,
    q_active: np.ndarray,
    sensor: SensorModel | None = None,
    seed: int = 0,
) -> MeasurementLog:
    """The log a tracker would record on ``true_robot`` moving through ``q_active``.

    Args:
        true_robot: The simulated real arm.
        task: Frame, measured axes (position axes only) and logged joints.
        times: Sample times (K,) [s].
        q_active: Joint positions (K, n) [rad] of the task's joints.
        sensor: Noise, dropout, outliers; default :class:`SensorModel` ``()``. ``None`` fields
            can be zeroed for a clean log.
        seed: Seed of the corruption.
    """
    sensor = sensor or SensorModel()
    if task.has_orientation:
        raise InvalidArgument("task", "simulated logs measure positions only (axes x, y, z)")
    model = true_robot.model
    data = model.createData()
    fid = true_robot.frame_id(task.frame)
    rows = list(task.rows)
    K = len(times)
    x = np.zeros((K, task.dim))
    for k in range(K):
        q = task.configuration(q_active[k])
        pin.framesForwardKinematics(model, data, q)
        x[k] = data.oMf[fid].translation[rows]
    rng = np.random.default_rng(seed)
    x += rng.normal(0.0, sensor.noise_std, size=x.shape) if sensor.noise_std > 0 else 0.0
    if sensor.outliers:
        starts = rng.choice(K - sensor.outlier_length, size=sensor.outliers, replace=False)
        for s in starts:
            direction = rng.normal(size=task.dim)
            direction /= np.linalg.norm(direction)
            size = sensor.outlier_size * rng.uniform(1, 3)
            x[s : s + sensor.outlier_length] += size * direction
    if sensor.dropout > 0:
        x[rng.uniform(size=K) < sensor.dropout] = np.nan
    return MeasurementLog(
        np.asarray(times, dtype=float).copy(), task.joints, np.array(q_active), task.axes, x
    )
