r"""The offset between two clocks, from the marker's speed: joint log and tracker export that
do not share a time base.

A motion-capture export usually counts time from the start of its capture, a robot
controller's joint log from its own epoch: the two stamps differ by a constant ``c`` [s] that
may be anything (hours), far beyond the latency search of :mod:`adaptkin.calibration.latency`
(``+-max_latency``, 0.5 s by default). Whatever frame the tracker measures in, the **speed** of
the marker is the same in every frame (a rigid change of frame keeps distances), so the
tracker's speed ``s_m(t)`` and the speed predicted from the joint log with the nominal model,
``s_j(t) = |d/dt p(q(t))|`` (``p`` the position of the measured frame's origin), are the same
signal shifted by ``c``:

.. math::  s_m(t) \approx s_j(t - c).

The unknown marker offset ``m`` adds ``|omega x m|`` to the speed and the geometric errors a few
per cent: the shape of the two signals still matches. :func:`estimate_clock_offset` samples both
on one grid of step ``resolution`` (the joints by their interpolant, the tracker by linear
interpolation between samples no more than two periods apart; the speed by central differences,
and nowhere across a gap or a dropout) and computes, for every shift, Pearson's correlation of
the overlapping valid samples (masked normalised cross-correlation, six FFT correlations;
Padfield 2012, IEEE Trans. Image Processing 21). The best shift whose overlap covers at least
``min_overlap`` of the shorter signal is ``c``, to within ``resolution``; the latency search then
refines ``c + d`` around it (``align_recording(..., clock_offset="auto")``).

**Not silently guessed.** A best correlation below ``min_correlation`` (the streams are not of
the same motion) or a second peak, more than ``separation`` away, within ``ambiguity`` of the
best (a motion repeated exactly: its repetitions look alike) is an error that names both
candidates, and ``--clock-offset S`` fixes ``c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import correlate, correlation_lags

from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.io.alignment import TimedStreams
from adaptkin.model.robot import Robot

__all__ = ["ClockOffset", "estimate_clock_offset", "frame_speed", "tracker_speed"]

#: Most grid points of a signal; a longer recording is sampled on a coarser grid.
MAX_POINTS = 200_000


@dataclass(frozen=True)
class ClockOffset:
    """Result of :func:`estimate_clock_offset`.

    Attributes:
        offset: ``c`` [s]: the tracker stamp of the moment the joint log stamps ``t`` is
            ``t + c`` (before the latency).
        correlation: Pearson's correlation of the two speeds at ``c``.
        overlap: Seconds of valid samples that overlap at ``c``.
        resolution: The grid's step [s]: ``c`` is known to about this.
        runner_up: The best shift more than ``separation`` from ``c`` [s], and its
            correlation.
    """

    offset: float
    correlation: float
    overlap: float
    resolution: float
    runner_up: tuple[float, float]

    def details(self) -> dict[str, Any]:
        """JSON-ready (``alignment.json: clock_offset``)."""
        return {
            "offset_s": self.offset,
            "correlation": self.correlation,
            "overlap_s": self.overlap,
            "resolution_s": self.resolution,
            "runner_up_offset_s": self.runner_up[0],
            "runner_up_correlation": self.runner_up[1],
        }


def frame_speed(robot: Robot, frame: str, streams: TimedStreams, grid: np.ndarray) -> np.ndarray:
    """Speed (G,) [m/s] of ``frame``'s origin on ``grid`` [s] (joint time), from the joint
    interpolant and the nominal model; NaN outside the joint stream and next to its gaps."""
    q, inside = streams.joints_at(grid)
    names = streams.recording.joints.names
    positions = np.full((len(grid), 3), np.nan)
    if inside.any():
        full = robot.configurations(names, q[inside])
        fid = robot.frame_id(frame)
        positions[inside] = np.array([robot.frame_position(c, fid) for c in full])
    return _speed(positions, grid[1] - grid[0])


def tracker_speed(streams: TimedStreams, grid: np.ndarray) -> np.ndarray:
    """Speed (G,) [m/s] of the measured point on ``grid`` [s] (tracker time): linear
    interpolation between valid samples no more than two median periods apart, NaN elsewhere."""
    t, x = streams.t_measured, streams.x[:, :3]
    valid = np.all(np.isfinite(x), axis=1)
    t, x = t[valid], x[valid]
    positions = np.full((len(grid), 3), np.nan)
    if len(t) < 2:
        return positions[:, 0]
    period = float(np.median(np.diff(t)))
    right = np.clip(np.searchsorted(t, grid), 1, len(t) - 1)
    left = right - 1
    ok = (grid >= t[left]) & (grid <= t[right]) & (t[right] - t[left] <= 2 * period)
    w = (grid[ok] - t[left][ok]) / (t[right][ok] - t[left][ok])
    positions[ok] = (1 - w)[:, None] * x[left][ok] + w[:, None] * x[right][ok]
    return _speed(positions, grid[1] - grid[0])


def _speed(positions: np.ndarray, step: float) -> np.ndarray:
    """Central-difference speed; NaN wherever a neighbour is missing."""
    speed = np.full(len(positions), np.nan)
    speed[1:-1] = np.linalg.norm(positions[2:] - positions[:-2], axis=1) / (2 * step)
    return speed


def _masked_correlation(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pearson's correlation (L,) and overlap counts (L,) of ``a[n + l]`` with ``b[n]`` over
    the samples where both are finite, for every lag ``l`` of ``correlation_lags``."""
    ma, mb = np.isfinite(a).astype(float), np.isfinite(b).astype(float)
    a0, b0 = np.where(ma > 0, a, 0.0), np.where(mb > 0, b, 0.0)

    def c(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return correlate(u, v, mode="full", method="fft")

    n = np.rint(c(ma, mb))
    sa, sb, sab = c(a0, mb), c(ma, b0), c(a0, b0)
    saa, sbb = c(a0 * a0, mb), c(ma, b0 * b0)
    with np.errstate(invalid="ignore", divide="ignore"):
        safe = np.maximum(n, 1.0)
        covariance = sab - sa * sb / safe
        variance = (saa - sa * sa / safe) * (sbb - sb * sb / safe)
        r = np.where((n > 2) & (variance > 0), covariance / np.sqrt(np.abs(variance)), -np.inf)
    return r, n


def estimate_clock_offset(
    robot: Robot,
    frame: str,
    streams: TimedStreams,
    resolution: float = 0.01,
    min_overlap: float = 0.5,
    min_correlation: float = 0.8,
    separation: float = 1.0,
    ambiguity: float = 0.02,
) -> ClockOffset:
    """Estimate the clock offset ``c`` (module docstring).

    Args:
        robot: The nominal robot.
        frame: The frame that carries the marker.
        streams: Both streams, on their own stamps (:func:`adaptkin.io.alignment.timed_streams`).
        resolution: Grid step [s] (coarser for recordings of more than ``MAX_POINTS`` steps).
        min_overlap: Fraction of the shorter signal's valid samples a shift must overlap.
        min_correlation: Below this best correlation, the streams do not match.
        separation: A second peak must be this far from the best [s] to count as another.
        ambiguity: A second peak within this of the best correlation makes ``c`` ambiguous.

    Raises:
        InvalidArgument: A non-positive ``resolution`` or ``min_overlap`` outside (0, 1].
        NotIdentifiable: Too few samples, no match, or an ambiguous one.
    """
    if not resolution > 0 or not 0 < min_overlap <= 1:
        raise InvalidArgument("resolution", "need resolution > 0 [s] and 0 < min_overlap <= 1")
    hint = "fix the clock offset (--clock-offset S, seconds to subtract from the tracker's stamps)"
    first, last = streams.span
    tm = streams.t_measured
    step = max(resolution, max(last - first, tm[-1] - tm[0]) / MAX_POINTS)
    joint_grid = np.arange(first, last, step)
    tracker_grid = np.arange(tm[0], tm[-1], step)
    if len(joint_grid) < 10 or len(tracker_grid) < 10:
        raise NotIdentifiable("the recordings are too short to match their speeds", hint=hint)
    a = tracker_speed(streams, tracker_grid)
    b = frame_speed(robot, frame, streams, joint_grid)
    r, n = _masked_correlation(a, b)
    lags = correlation_lags(len(a), len(b), mode="full")
    shortest = min(np.isfinite(a).sum(), np.isfinite(b).sum())
    r = np.where(n >= min_overlap * shortest, r, -np.inf)
    if not np.isfinite(r).any():
        raise NotIdentifiable(
            "the two recordings overlap at no clock offset by enough samples", hint=hint
        )
    offsets = tracker_grid[0] - joint_grid[0] + lags * step
    best = int(np.argmax(r))
    far = np.abs(offsets - offsets[best]) > separation
    other = int(np.argmax(np.where(far, r, -np.inf))) if far.any() else best
    runner_up = (float(offsets[other]), float(r[other]) if far.any() else float("-inf"))
    result = ClockOffset(float(offsets[best]), float(r[best]), float(n[best] * step), step,
                         runner_up)  # fmt: skip
    if result.correlation < min_correlation:
        raise NotIdentifiable(
            f"the tracker's speed matches the joint log's at no clock offset (best correlation "
            f"{result.correlation:.2f} at {result.offset:.3f} s, need {min_correlation}): are "
            "they of the same motion, and is --frame the tracked one?",
            hint=hint,
        )
    if far.any() and runner_up[1] >= result.correlation - ambiguity:
        raise NotIdentifiable(
            f"the clock offset is ambiguous: {result.offset:.3f} s (correlation "
            f"{result.correlation:.3f}) or {runner_up[0]:.3f} s ({runner_up[1]:.3f}); a motion "
            "repeated exactly looks the same at each repetition",
            hint=hint,
        )
    return result
