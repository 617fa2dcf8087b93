r"""Two streams on two clocks made into one log: joint states interpolated to measurement stamps.

A bag (:func:`adaptkin.io.rosbag.read_bag`) holds joint states stamped ``t_j`` on the robot's
clock and measurements stamped ``t_m`` on the tracker's. A constant **latency** ``d`` [s] links
them: the measurement stamped ``t_m`` saw the arm as it was at joint time ``t_m - d`` (``d > 0``:
the tracker's stamps are late, by transport, processing or a clock offset). The log's sample
``k`` is then

.. math::  t_k = t_{m,k} - d - t_0, \qquad q_k = q(t_{m,k} - d), \qquad x_k = x_{m,k},

``t_0`` the first joint stamp (:attr:`Alignment.time_origin_ns`, so times stay small), ``q(t)``
the interpolant of the joint stream: a cubic spline (``method="cubic"``, default) or linear
segments (``"linear"``) through the joint samples, per joint, continuous joints unwrapped first
(``numpy.unwrap``, so that a turn through ``+-pi`` is not interpolated the long way round).

**Not silently bridged.** Stamps are sorted (out-of-order ones counted) and repeated stamps keep
their first sample (counted). A **gap** is an interval between successive samples longer than
``gap_periods`` (5) times the stream's median period. The joint interpolant is built per stretch
between gaps and is not evaluated across one: a measurement whose ``t_m - d`` falls in a joint
gap, or outside the joint stream, is dropped and counted. Gaps of the measurement stream are
reported (nothing interpolates measurements). No overlap at all in time is an error.

Finding ``d`` is :func:`adaptkin.calibration.latency.estimate_latency`; this module applies a
given one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import MeasurementLog
from adaptkin.io.rosbag import BagRecording, Stream
from adaptkin.model.robot import Robot

__all__ = [
    "DEFAULT_GAP_PERIODS",
    "METHODS",
    "Alignment",
    "JointInterpolator",
    "StreamQuality",
    "TimedStreams",
    "align",
    "check_overlap",
    "timed_streams",
]

#: An interval longer than this many median periods is a gap.
DEFAULT_GAP_PERIODS = 5.0
#: Joint interpolants.
METHODS = ("cubic", "linear")
_NS = 1e-9


@dataclass
class StreamQuality:
    """What a stream's stamps look like.

    Attributes:
        topic: The topic.
        samples: Samples kept (sorted, repeated stamps removed).
        period: Median interval [s]; ``rate = 1 / period`` [Hz].
        duplicates: Samples dropped for repeating a stamp.
        reordered: Samples whose stamp was earlier than the one before (sorted).
        gaps: ``(start, end)`` [s, on the log's time axis before the latency] of each gap.
        stamp_source: ``"header"`` or ``"bag"``.
    """

    topic: str
    samples: int
    period: float
    duplicates: int
    reordered: int
    gaps: list[tuple[float, float]]
    stamp_source: str

    @property
    def rate(self) -> float:
        """Median rate [Hz]."""
        return 1.0 / self.period if self.period > 0 else float("nan")

    def summary(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "topic": self.topic,
            "samples": self.samples,
            "rate_hz": self.rate,
            "duplicates": self.duplicates,
            "reordered": self.reordered,
            "gaps_s": [list(g) for g in self.gaps],
            "stamp_source": self.stamp_source,
        }

    def line(self) -> str:
        """One line for the console."""
        gaps = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in self.gaps[:5])
        more = f" (+{len(self.gaps) - 5} more)" if len(self.gaps) > 5 else ""
        return (
            f"{self.topic}: {self.samples} samples at {self.rate:.1f} Hz ({self.stamp_source} "
            f"stamps), {self.duplicates} repeated stamps dropped, {self.reordered} out of order, "
            f"{len(self.gaps)} gaps" + (f": {gaps}{more}" if self.gaps else "")
        )


def _clean(stream: Stream) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Stamps sorted and unique [ns], their values, repeated and out-of-order counts."""
    stamps = np.asarray(stream.stamps, dtype=np.int64)
    reordered = int(np.sum(np.diff(stamps) < 0))
    order = np.argsort(stamps, kind="stable")
    stamps, values = stamps[order], np.asarray(stream.values, dtype=float)[order]
    keep = np.concatenate([[True], np.diff(stamps) > 0]) if len(stamps) else np.zeros(0, bool)
    return stamps[keep], values[keep], int((~keep).sum()), reordered


def _gaps(t: np.ndarray, gap_periods: float) -> tuple[float, np.ndarray]:
    """Median period [s] and the indices ``i`` with ``t[i + 1] - t[i]`` a gap."""
    dt = np.diff(t)
    period = float(np.median(dt)) if dt.size else 0.0
    return period, np.flatnonzero(dt > gap_periods * period) if dt.size else np.zeros(0, int)


class JointInterpolator:
    """``q(t)`` through joint samples, per stretch between gaps (module docstring).

    Args:
        t: Sorted unique times (K,) [s].
        q: Joint positions (K, n) [rad, m].
        continuous: Mask (n,) of continuous joints (unwrapped first).
        breaks: Indices ``i`` where ``(t[i], t[i + 1])`` is a gap.
        method: ``"cubic"`` or ``"linear"``.
    """

    def __init__(self, t: np.ndarray, q: np.ndarray, continuous: np.ndarray, breaks: np.ndarray,
                 method: str = "cubic") -> None:  # fmt: skip
        if method not in METHODS:
            raise InvalidArgument("method", f"unknown interpolation {method!r}; valid: {METHODS}")
        q = np.array(q, dtype=float)
        if np.any(continuous):
            q[:, continuous] = np.unwrap(q[:, continuous], axis=0)
        self.method = method
        edges = np.concatenate([[0], np.asarray(breaks) + 1, [len(t)]])
        self.segments = [(t[a:b], q[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
        self._splines = [
            CubicSpline(ts, qs, axis=0) if method == "cubic" and len(ts) > 1 else None
            for ts, qs in self.segments
        ]

    def __call__(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q (K, n), inside (K,))``: positions at ``times`` [s], and which lie inside a
        stretch (elsewhere ``q`` is NaN)."""
        times = np.asarray(times, dtype=float)
        n = self.segments[0][1].shape[1]
        out = np.full((len(times), n), np.nan)
        inside = np.zeros(len(times), dtype=bool)
        for (ts, qs), spline in zip(self.segments, self._splines, strict=True):
            if len(ts) < 2:
                continue
            mask = (times >= ts[0]) & (times <= ts[-1])
            if not mask.any():
                continue
            inside |= mask
            if spline is not None:
                out[mask] = spline(times[mask])
            else:
                out[mask] = np.stack([np.interp(times[mask], ts, qs[:, j]) for j in range(n)], 1)
        return out, inside


@dataclass
class TimedStreams:
    """A recording's streams cleaned, on one time axis, ready to align at any latency.

    Attributes:
        recording: The bag's streams.
        time_origin_ns: ``t_0``, the first joint stamp [ns].
        t_measured: Measurement stamps ``t_m - t_0`` (M,) [s], sorted and unique.
        x: The measurements (M, m) [m, rad].
        joints_at: The joint interpolant.
        joint_quality, measurement_quality: The streams' stamps.
        span: ``(first, last)`` joint time [s].
    """

    recording: BagRecording
    time_origin_ns: int
    t_measured: np.ndarray
    x: np.ndarray
    joints_at: JointInterpolator
    joint_quality: StreamQuality
    measurement_quality: StreamQuality
    span: tuple[float, float]


def timed_streams(
    recording: BagRecording,
    robot: Robot,
    gap_periods: float = DEFAULT_GAP_PERIODS,
    method: str = "cubic",
) -> TimedStreams:
    """Clean both streams, find their gaps and build the joint interpolant.

    Raises:
        InvalidArgument: ``gap_periods`` is not above 1, or an unknown ``method``.
        LogFormatError: Fewer than two joint samples.
    """
    if not gap_periods > 1:
        raise InvalidArgument("gap_periods", f"must be > 1 period, got {gap_periods}")
    js, ms = recording.joints, recording.measurement
    tj_ns, q, dup_j, reo_j = _clean(js)
    tm_ns, x, dup_m, reo_m = _clean(ms)
    if len(tj_ns) < 2:
        raise LogFormatError(str(recording.path), [f"{js.topic!r}: fewer than 2 joint samples"])
    origin = int(tj_ns[0])
    tj, tm = (tj_ns - origin) * _NS, (tm_ns - origin) * _NS
    period_j, breaks_j = _gaps(tj, gap_periods)
    period_m, breaks_m = _gaps(tm, gap_periods)
    continuous = np.array([robot.model.joints[robot.joint_id(n)].nq == 2 for n in js.names])
    quality_j = StreamQuality(js.topic, len(tj), period_j, dup_j, reo_j,
                              [(float(tj[i]), float(tj[i + 1])) for i in breaks_j],
                              js.stamp_source)  # fmt: skip
    quality_m = StreamQuality(ms.topic, len(tm), period_m, dup_m, reo_m,
                              [(float(tm[i]), float(tm[i + 1])) for i in breaks_m],
                              ms.stamp_source)  # fmt: skip
    interpolator = JointInterpolator(tj, q, continuous, breaks_j, method)
    return TimedStreams(recording, origin, tm, x, interpolator, quality_j, quality_m,
                        (float(tj[0]), float(tj[-1])))  # fmt: skip


def _no_overlap(streams: TimedStreams, note: str) -> LogFormatError:
    recording, origin = streams.recording, streams.time_origin_ns * _NS
    first, last = streams.span
    tm = streams.t_measured
    return LogFormatError(
        str(recording.path),
        [
            f"no overlap in time: joint states {recording.joints.topic!r} cover "
            f"{origin + first:.3f}-{origin + last:.3f} s, measurements "
            f"{recording.measurement.topic!r} {origin + tm[0]:.3f}-{origin + tm[-1]:.3f} s "
            f"(stamps of the bag's clocks; {note}; a tracker counting from its own start: "
            "--clock-offset auto finds the offset from the marker's speed)"
        ],
    )


def check_overlap(streams: TimedStreams, max_latency: float) -> None:
    """Raise unless some measurement lies within the joint stream for some latency in
    ``[-max_latency, max_latency]`` [s].

    Raises:
        LogFormatError: No overlap in time, with both streams' spans.
    """
    first, last = streams.span
    t = streams.t_measured
    if not np.any((t >= first - max_latency) & (t <= last + max_latency)):
        raise _no_overlap(streams, f"for any latency within +-{max_latency} s")


@dataclass
class Alignment:
    """How a log was made from a bag (:func:`align`): latency, counts, the streams' stamps.

    Attributes:
        latency: ``d`` [s] applied.
        latency_std: Its standard deviation [s] (NaN when fixed by the user).
        latency_source: ``"estimated"`` or ``"fixed"``.
        time_origin_ns: ``t_0`` [ns] of the bag's clock; log time ``t`` is ``t_m - d - t_0``.
        measurements: Measurements in the bag (after removing repeated stamps).
        used: Measurements in the log.
        dropped_in_gaps: Measurements dropped because ``t_m - d`` falls in a joint gap.
        dropped_outside: Measurements dropped because ``t_m - d`` is outside the joint stream.
        joints, measurement: The streams' stamps.
        method: The joint interpolant.
        notes: What the reader noticed.
        latency_details: What the estimate adds (its search), if estimated.
        kept: Mask over the measurements (sorted, repeated stamps removed) of those in the log.
    """

    latency: float
    latency_std: float
    latency_source: str
    time_origin_ns: int
    measurements: int
    used: int
    dropped_in_gaps: int
    dropped_outside: int
    joints: StreamQuality
    measurement: StreamQuality
    method: str
    notes: list[str] = field(default_factory=list)
    latency_details: dict[str, Any] = field(default_factory=dict)
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def summary(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "latency_s": self.latency,
            "latency_std_s": self.latency_std,
            "latency_source": self.latency_source,
            "time_origin_ns": self.time_origin_ns,
            "measurements": self.measurements,
            "used": self.used,
            "dropped_in_joint_gaps": self.dropped_in_gaps,
            "dropped_outside_joint_stream": self.dropped_outside,
            "interpolation": self.method,
            "joint_states": self.joints.summary(),
            "measurement": self.measurement.summary(),
            "notes": self.notes,
            "latency_search": self.latency_details,
        }

    def lines(self) -> list[str]:
        """The console summary."""
        clock = self.latency_details.get("clock_offset")
        if clock is not None:  # seconds to hours: the clock offset and the latency in one
            how = (f"{clock['source']} {clock['offset_s']:.3f} s" +
                   (f", speeds' correlation {clock['correlation']:.3f}"
                    if "correlation" in clock else ""))  # fmt: skip
            latency = f"clock offset + latency {self.latency:.6f} s"
            if self.latency_source != "fixed":
                latency += f" +- {self.latency_std * 1e3:.3f} ms"
            latency += f" (clock offset {how})"
        elif self.latency_source == "fixed":
            latency = f"latency {self.latency * 1e3:.3f} ms (fixed)"
        else:
            latency = (
                f"latency {self.latency * 1e3:.3f} +- {self.latency_std * 1e3:.3f} ms (estimated)"
            )
        return [
            latency + f"; {self.used} of {self.measurements} measurements aligned, "
            f"{self.dropped_in_gaps} dropped in joint-state gaps, {self.dropped_outside} outside "
            "the joint states",
            self.joints.line(),
            self.measurement.line(),
            *self.notes,
        ]


def align(
    streams: TimedStreams,
    latency: float,
    latency_std: float = float("nan"),
    latency_source: str = "fixed",
    latency_details: dict[str, Any] | None = None,
) -> tuple[MeasurementLog, Alignment]:
    """The log at latency ``d`` (module docstring) and how it was made.

    Raises:
        InvalidArgument: A non-finite latency.
        LogFormatError: No measurement falls inside the joint stream (no overlap in time).
    """
    if not np.isfinite(latency):
        raise InvalidArgument("latency", f"must be finite, got {latency}")
    recording = streams.recording
    shifted = streams.t_measured - latency
    q, inside = streams.joints_at(shifted)
    first, last = streams.span
    within = (shifted >= first) & (shifted <= last)
    if not inside.any():
        raise _no_overlap(streams, f"latency {latency} s applied")
    js, ms = recording.joints, recording.measurement
    log = MeasurementLog(shifted[inside], js.names, q[inside], ms.names, streams.x[inside])
    notes = [f"{js.topic}: {n}" for n in js.notes] + [f"{ms.topic}: {n}" for n in ms.notes]
    if ms.frame_id:
        notes.append(f"measurements are in frame {ms.frame_id!r}")
    report = Alignment(
        latency=float(latency),
        latency_std=float(latency_std),
        latency_source=latency_source,
        time_origin_ns=streams.time_origin_ns,
        measurements=len(shifted),
        used=int(inside.sum()),
        dropped_in_gaps=int((within & ~inside).sum()),
        dropped_outside=int((~within).sum()),
        joints=streams.joint_quality,
        measurement=streams.measurement_quality,
        method=streams.joints_at.method,
        notes=notes,
        latency_details=latency_details or {},
        kept=inside,
    )
    return log, report
