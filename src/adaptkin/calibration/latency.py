r"""The latency between a bag's joint states and its measurements, from the fit it gives.

The measurement stamped ``t_m`` saw the arm at joint time ``t_m - d``
(:mod:`adaptkin.io.alignment`). For a trial ``d``, a **quick batch calibration** scores how well
the aligned data fit a geometric model: with ``q_k = q(t_{m,k} - d)``,

1. the full model's predictions ``x_0(q_k)`` and ``theta``-Jacobians ``Y(q_k)``
   (:class:`~adaptkin.model.geometric_model.GeometricModel` with every translation, rotation,
   offset, base and marker parameter), linearised at the nominal for the coarse grid and, for
   the fine search, at the full fit (:func:`~adaptkin.calibration.geometric_fit.fit_geometry`)
   at the coarse grid's best delay: linearised at the nominal, what one linear step leaves
   of a large marker offset or tracker rotation (second-order terms, millimetres) correlates
   with the velocity and biases ``d`` (by 0.28 ms, 2.5 times its stated uncertainty, on a UR5
   with an 80 mm marker and a tracker turned 1.2 rad; 0.007 ms after re-linearising);
2. the measurements brought into the URDF root frame by the rigid transform that best maps the
   predictions onto them (Kabsch, :func:`~adaptkin.calibration.geometric_fit.registration`), so
   that a tracker in a frame of its own is handled;
3. one linear least-squares step ``Y_r dtheta = x_reg - x_0`` on the well-determined directions
   (:func:`~adaptkin.calibration.batch.subspace_fit`), whose residual sum of squares is
   ``RSS(d)`` [m^2].

A wrong ``d`` leaves a residual ``~ v(t) (d - d_true)``, ``v`` the marker's velocity, that no
configuration-dependent parameter can absorb, so ``RSS`` is least at the true latency.

**Search** (:func:`estimate_latency`), coarse to fine: ``RSS`` on ``coarse_points`` delays evenly
over ``[-max_latency, max_latency]`` (directions of the fit from the SVD at ``d = 0``, every
sample); at the best one, the model is re-linearised at the full fit there, and the robust
linear fit fixes the directions and rejects outliers once (kept
fixed from then on, so that ``RSS`` is smooth in ``d``); then grids of 11 points over
``+-1`` step around the best, the step divided by 5 each time, down to 1 ms; last, a parabola
through 5 delays ``h = 1 ms`` apart around the best: its vertex is the estimate ``d``, and its
curvature the uncertainty,

.. math::  \mathrm{Var}(d) \approx \frac{2 \sigma^2}{\mathrm{RSS}''(d)}, \qquad
           \sigma^2 = \frac{\mathrm{RSS}(d)}{N - r - 1},

``N`` the residual rows, ``r`` the fit's directions (the Gauss-Newton covariance of ``d`` as a
parameter of the fit). Only measurements whose ``t_m - d`` lies within the joint stream, away
from its gaps, for every ``d`` of the range enter the search (at most ``max_samples``, evenly
decimated), so that every trial is scored on the same samples.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from adaptkin.calibration.batch import subspace_fit
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry, registration
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.io.alignment import Alignment, TimedStreams, align, check_overlap
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot

__all__ = ["LatencyEstimate", "align_recording", "estimate_latency"]

#: Spacing of the final parabola's delays [s].
PARABOLA_STEP = 1e-3


@dataclass
class LatencyEstimate:
    """Result of :func:`estimate_latency`.

    Attributes:
        latency: ``d`` [s].
        std: Its standard deviation [s], from the curvature of ``RSS(d)``.
        delays: Every delay tried [s], in order.
        costs: ``RSS / N`` at each [m^2].
        samples: Measurements used.
        rejected: Of those, rejected as outliers by the robust fit.
        directions: ``r``, the fit's determined directions.
        rms: Residual RMS per axis at ``d`` [m].
    """

    latency: float
    std: float
    delays: np.ndarray
    costs: np.ndarray
    samples: int
    rejected: int
    directions: int
    rms: float

    def details(self) -> dict[str, Any]:
        """JSON-ready, for :attr:`adaptkin.io.alignment.Alignment.latency_details`."""
        order = np.argsort(self.delays)
        return {
            "samples": self.samples,
            "rejected": self.rejected,
            "directions": self.directions,
            "residual_rms_m": self.rms,
            "delays_s": self.delays[order].tolist(),
            "mean_square_m2": self.costs[order].tolist(),
        }


class _Scorer:
    """``RSS(d)`` of the quick fit on a fixed set of measurements (module docstring)."""

    def __init__(self, robot: Robot, frame: str, streams: TimedStreams, t: np.ndarray,
                 x: np.ndarray) -> None:  # fmt: skip
        names = preset_names(robot, frame, "full", base=True, marker=True)
        self.geometry = GeometricModel(robot, frame, names)
        self.linearization = self.geometry.linearize(np.zeros(self.geometry.size))
        self.robot, self.streams, self.t, self.x = robot, streams, t, x
        self.joints = streams.recording.joints.names
        self.basis = np.zeros((self.geometry.size, 0))
        self.keep = np.ones(len(t), dtype=bool)
        self.tried: dict[float, float] = {}

    def system(self, delay: float) -> tuple[np.ndarray, np.ndarray]:
        """``Y`` (K, 3, p) and ``x_reg - x_0`` (K, 3) at ``delay``."""
        q, _ = self.streams.joints_at(self.t - delay)
        full = self.robot.configurations(self.joints, q)
        x0, _, Y = self.linearization.evaluate_many(full)
        pose = registration(x0, self.x)
        registered = (self.x - pose.translation) @ pose.rotation  # R^T (x - p), row-wise
        return Y[:, :3], registered - x0

    def fix(self, delay: float, threshold: float, rcond: float) -> tuple[int, int]:
        """The model re-linearised at the full fit at ``delay``, then the directions and
        outliers of the robust linear fit there; all three fixed from then on."""
        q, _ = self.streams.joints_at(self.t - delay)
        full = self.robot.configurations(self.joints, q)
        settings = FitSettings(outlier_threshold=threshold, rcond=rcond)
        theta = fit_geometry(self.geometry, full, self.x, None, settings).theta
        self.linearization = self.geometry.linearize(theta)
        Y, y = self.system(delay)
        fit = subspace_fit(Y.reshape(-1, Y.shape[2]), y.ravel(), np.zeros(Y.shape[2]), 3,
                           rcond, threshold)  # fmt: skip
        self.basis, self.keep = fit.basis, fit.keep
        self.tried.clear()
        return fit.rank, int((~fit.keep).sum())

    def initial_basis(self, rcond: float) -> None:
        """The determined directions at ``d = 0``: eigenvectors of ``A^T A`` above
        ``(rcond s_1)^2``."""
        Y, _ = self.system(0.0)
        values, vectors = np.linalg.eigh(np.einsum("kap,kaq->pq", Y, Y))
        self.basis = vectors[:, values > rcond**2 * values[-1]]

    def rss(self, delay: float) -> float:
        """``RSS(d)`` [m^2] of the least-squares fit on the fixed directions and samples.

        The products are ``einsum`` loops, not BLAS calls: a threaded BLAS on tall, thin
        matrices is slow when the machine's cores are busy."""
        delay = float(delay)
        if delay not in self.tried:
            Y, y = self.system(delay)
            Yr = np.einsum("kap,pr->kar", Y[self.keep], self.basis)
            y = y[self.keep]
            z = np.linalg.solve(np.einsum("kar,kas->rs", Yr, Yr), np.einsum("kar,ka->r", Yr, y))
            self.tried[delay] = float(np.sum((y - np.einsum("kar,r->ka", Yr, z)) ** 2))
        return self.tried[delay]

    def best(self, delays: np.ndarray) -> float:
        return float(delays[int(np.argmin([self.rss(d) for d in delays]))])


def _search_samples(streams: TimedStreams, max_latency: float, max_samples: int) -> np.ndarray:
    """Indices of measurements inside one stretch of the joint stream for every delay."""
    t = streams.t_measured
    ok = np.zeros(len(t), dtype=bool)
    for ts, _ in streams.joints_at.segments:
        if len(ts) > 1:
            ok |= (t - max_latency >= ts[0]) & (t + max_latency <= ts[-1])
    ok &= np.all(np.isfinite(streams.x[:, :3]), axis=1)
    index = np.flatnonzero(ok)
    stride = max(1, int(np.ceil(len(index) / max_samples)))
    return index[::stride]


def estimate_latency(
    robot: Robot,
    frame: str,
    streams: TimedStreams,
    max_latency: float = 0.5,
    coarse_points: int = 51,
    max_samples: int = 600,
    rcond: float = 1e-5,
    outlier_threshold: float = 5.0,
) -> LatencyEstimate:
    """Estimate the latency ``d`` by the coarse-to-fine search of the module docstring.

    Args:
        robot: The nominal robot (from a URDF file).
        frame: The frame that carries the marker.
        streams: The bag's streams (:func:`adaptkin.io.alignment.timed_streams`).
        max_latency: Half-width of the search range [s].
        coarse_points: Delays of the first grid (its step must resolve the motion: at most a
            tenth of its fastest period).
        max_samples: Most measurements used.
        rcond, outlier_threshold: Of the quick fit (:func:`adaptkin.calibration.batch.
            subspace_fit`).

    Raises:
        InvalidArgument: ``max_latency`` not positive or ``coarse_points`` below 5.
        NotIdentifiable: Too few measurements overlap the joint states over the range, the
            best delay is at the range's edge, or ``RSS`` has no clear minimum (no curvature, or
            an uncertainty above the first grid's step: the arm hardly moves).
    """
    if not max_latency > 0 or coarse_points < 5:
        raise InvalidArgument("max_latency", "need max_latency > 0 [s] and coarse_points >= 5")
    index = _search_samples(streams, max_latency, max_samples)
    hint = "fix the latency (--latency S) or narrow the search (--max-latency)"
    if len(index) < 20:
        raise NotIdentifiable(
            f"only {len(index)} measurements lie within the joint states for every delay in "
            f"+-{max_latency} s",
            hint=hint,
        )
    scorer = _Scorer(robot, frame, streams, streams.t_measured[index], streams.x[index, :3])
    scorer.initial_basis(rcond)
    step = coarse_step = 2 * max_latency / (coarse_points - 1)
    best = scorer.best(np.linspace(-max_latency, max_latency, coarse_points))
    coarse = dict(scorer.tried)
    directions, rejected = scorer.fix(best, outlier_threshold, rcond)
    while step > PARABOLA_STEP:
        best = scorer.best(best + np.linspace(-step, step, 11))
        step /= 5
    h = PARABOLA_STEP
    for _ in range(5):
        delays = best + h * np.arange(-2, 3)
        a, b, _c = np.polyfit(delays - best, [scorer.rss(d) for d in delays], 2)
        if not a > 0:
            raise NotIdentifiable(
                "the fit does not depend on the latency (does the arm move?)",
                hint="record a motion of the joints, or fix the latency (--latency S)",
            )
        vertex = best - b / (2 * a)
        if abs(vertex - best) <= h:
            break
        best = float(np.clip(vertex, best - 2 * h, best + 2 * h))
    if abs(vertex) >= max_latency - step:
        raise NotIdentifiable(
            f"the best latency {vertex:.4f} s is at the edge of the search range +-{max_latency} s",
            hint="widen the search (--max-latency) or fix it (--latency S)",
        )
    rows = 3 * int(scorer.keep.sum())
    rss = scorer.rss(vertex)
    sigma2 = rss / max(rows - directions - 1, 1)
    std = float(np.sqrt(sigma2 / a))
    if std > coarse_step:
        raise NotIdentifiable(
            f"the latency is not determined: its uncertainty {std:.3g} s exceeds the search's "
            f"first step {coarse_step:.3g} s (does the arm move?)",
            hint="record a faster or longer motion, or fix the latency (--latency S)",
        )
    tried = {**coarse, **scorer.tried}
    delays = np.array(list(tried))
    return LatencyEstimate(
        latency=float(vertex),
        std=std,
        delays=delays,
        costs=np.array([tried[d] for d in delays]) / rows,
        samples=len(index),
        rejected=rejected,
        directions=directions,
        rms=float(np.sqrt(rss / rows)),
    )


def align_recording(
    robot: Robot,
    frame: str,
    streams: TimedStreams,
    latency: float | None = None,
    max_latency: float = 0.5,
    clock_offset: float | str | None = None,
) -> tuple[MeasurementLog, Alignment]:
    """The log of a bag's streams at the given latency, or at the estimated one if None.

    With ``clock_offset`` (the tracker's clock ahead of the robot's by ``c`` [s], a number or
    ``"auto"``: :func:`adaptkin.calibration.clock_offset.estimate_clock_offset`), the latency
    is searched (or fixed) around ``c``: the log's latency is ``c + d``, and the alignment's
    ``latency_search`` records the clock offset.

    Raises:
        InvalidArgument: ``clock_offset`` neither a finite number nor ``"auto"``.
        LogFormatError: No overlap in time (:func:`adaptkin.io.alignment.align`).
        NotIdentifiable: The latency or the clock offset cannot be estimated.
    """
    offset, details = 0.0, {}
    if isinstance(clock_offset, str):
        if clock_offset != "auto":
            raise InvalidArgument("clock_offset", f"a number [s] or 'auto', got {clock_offset!r}")
        from adaptkin.calibration.clock_offset import estimate_clock_offset

        found = estimate_clock_offset(robot, frame, streams)
        offset, details = found.offset, {"clock_offset": {**found.details(), "source": "estimated"}}
    elif clock_offset is not None:
        if not np.isfinite(clock_offset):
            raise InvalidArgument("clock_offset", f"must be finite, got {clock_offset}")
        offset, details = float(clock_offset), {"clock_offset": {"offset_s": float(clock_offset),
                                                                 "source": "fixed"}}  # fmt: skip
    if latency is not None:
        log, alignment = align(streams, offset + latency)
        alignment.latency_details.update(details)
        return log, alignment
    shifted = replace(streams, t_measured=streams.t_measured - offset)
    check_overlap(shifted, max_latency)
    estimate = estimate_latency(robot, frame, shifted, max_latency)
    return align(streams, offset + estimate.latency, estimate.std, "estimated",
                 {**estimate.details(), **details})  # fmt: skip
