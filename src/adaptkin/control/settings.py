"""Gains and choices of the controller, and their exact JSON form (for saved states)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from adaptkin.estimation.estimator import DEFAULT_BOUND_HALF_WIDTH, EstimatorSettings
from adaptkin.estimation.robust import GateSettings
from adaptkin.exceptions import InvalidArgument

__all__ = ["DEFAULT_BOUND_HALF_WIDTH", "ControllerSettings", "settings_from_json", "settings_json"]


@dataclass(frozen=True)
class ControllerSettings:
    """Gains and choices of the controller and update law.

    Defaults are the paper's gains (Sec. V) and adaptkin's choices for what the paper leaves open.

    Attributes:
        control_gain: ``K_e`` [1/s], scalar or one value per task axis. Paper: 1.5.
        adaptation_gain: ``Gamma`` [m^2/(m s)] = [m/s] per unit of ``W^T e``, scalar or one per
            parameter. Paper: 0.5.
        learning_gain: ``k_cl``. Paper: 1e4.
        stack_size: History stack size N. Paper: 20.
        window: Integration window ``dt_w`` of eqs. (12)-(13) [s]. Not in the paper; 0.01 s.
        record_interval: Time between offers of a new window to the stack [s]; 0 offers every
            sample. Not in the paper; 0.01 s.
        min_excitation: Smallest ``||W_i||_F`` recorded (rejects windows without motion).
        bounds: ``(lower, upper)`` arrays (p,) [m] for the projection of footnote 3, or None for
            ``initial +- DEFAULT_BOUND_HALF_WIDTH``.
        singular_threshold: Below this smallest singular value of ``Jhat`` the inverse is damped.
        max_damping: Damping ``lambda`` [same units as Jhat] reached when ``Jhat`` is singular.
        max_joint_velocity: Optional symmetric limit on ``tau`` [rad/s], scalar or (n,). Windows
            are built from measured positions only, so they stay exact while ``tau`` is clipped.
        absolute_points: Also offer absolute-position points ``(Y(q_i), x_i - c(q_i))`` to the
            stack, every ``record_interval``, besides the windows. They satisfy
            ``X_i = W_i phi`` like the windows but also see the base translation, which window
            differences cannot (:mod:`adaptkin.calibration.identifiability`). Not in the paper; off
            by default
            (the paper preset), on for arms (:func:`adaptkin.arms.setup.arm_experiment`).
        max_window_ratio: A window whose actual length exceeds ``max_window_ratio * window``
            (after a gap in the samples or missing measurements) is not recorded.
        outlier_ratio: If set, windows are screened by
        :class:`adaptkin.estimation.robust.ResidualGate`
            with this ratio before being offered to the stack (robust rule); None: off.
        information: ``"stack"``: the paper's history stack of ``stack_size`` points
            (:class:`adaptkin.estimation.history_stack.HistoryStack`); ``"sum"``: every offered
            point is
            summed and none forgotten (:class:`adaptkin.estimation.history_stack.InformationSum`),
            so the
            learning term pulls towards the least-squares estimate over all data (use with
            ``record_interval=0`` to offer every sample; docs/performance.md).
    """

    control_gain: float | Sequence[float] = 1.5
    adaptation_gain: float | Sequence[float] = 0.5
    learning_gain: float = 1e4
    stack_size: int = 20
    window: float = 0.01
    record_interval: float = 0.01
    min_excitation: float = 1e-3
    bounds: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray] | None = None
    singular_threshold: float = 1e-3
    max_damping: float = 1e-2
    max_joint_velocity: float | Sequence[float] | None = None
    absolute_points: bool = False
    max_window_ratio: float = 3.0
    outlier_ratio: float | None = None
    information: str = "stack"

    def __post_init__(self) -> None:
        if self.information not in ("stack", "sum"):
            raise InvalidArgument(
                "information", f"must be 'stack' or 'sum', got {self.information!r}"
            )
        for name in (
            "learning_gain",
            "window",
            "record_interval",
            "singular_threshold",
            "min_excitation",
            "max_damping",
            "max_window_ratio",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidArgument(name, f"must be finite and >= 0, got {value}")
        if self.window <= 0:
            raise InvalidArgument("window", f"must be > 0 s, got {self.window}")
        if not self.max_window_ratio >= 1:
            raise InvalidArgument("max_window_ratio", f"must be >= 1, got {self.max_window_ratio}")
        if int(self.stack_size) < 1:
            raise InvalidArgument("stack_size", f"must be >= 1, got {self.stack_size}")
        if self.outlier_ratio is not None and not (
            np.isfinite(self.outlier_ratio) and self.outlier_ratio > 1
        ):
            raise InvalidArgument(
                "outlier_ratio",
                f"must be None (off) or a finite ratio > 1, got {self.outlier_ratio}",
            )

    @classmethod
    def for_arms(cls, information: str = "sum", **overrides: Any) -> ControllerSettings:
        """The settings for calibrating an arm: the paper's gains and update law (11), a
        window and an absolute-position point ``(Y(q_i), x_i - c(q_i))`` offered every sample,
        and the information sum as learning term (``information="sum"``: every point summed,
        none forgotten, which reaches the batch least-squares accuracy with noise,
        docs/performance.md), what ``adaptkin simulate`` uses. The sum never forgets, so one bad
        sample would stay in it for good: with the sum the outlier gate is on (ratio 5,
        :class:`adaptkin.estimation.robust.ResidualGate`); it screens tracker and encoder
        glitches alike (a window holding a sample whose ``q`` or ``x`` is off has a residual
        ``||X_i - W_i phihat||`` far beyond the running median, and an absolute point is only
        taken at the end of an accepted window).
        ``information="stack"``: the paper's history stack of 30 points instead, offered every
        0.01 s (singular-value maximisation; it keeps the best-conditioned points, so with noise
        it stays above the statistical limit).

        Args:
            information: ``"sum"`` (default) or ``"stack"``.
            **overrides: Any other field, e.g. ``outlier_ratio=None`` (no glitch gate) or
                ``max_joint_velocity=0.5``.

        Raises:
            InvalidArgument: Unknown ``information`` or a bad field value; TypeError for an
                unknown field name.
        """
        if information not in ("stack", "sum"):
            raise InvalidArgument("information", f"must be 'sum' or 'stack', got {information!r}")
        base: dict[str, Any] = {"stack_size": 30, "absolute_points": True}
        if information == "sum":
            base.update(information="sum", record_interval=0.0, outlier_ratio=5.0)
        return cls(**{**base, **overrides})

    def estimator(self) -> EstimatorSettings:
        """The estimator's part of these settings."""
        return EstimatorSettings(
            adaptation_gain=self.adaptation_gain,
            learning_gain=self.learning_gain,
            information=self.information,
            stack_size=int(self.stack_size),
            window=self.window,
            record_interval=self.record_interval,
            max_window_ratio=self.max_window_ratio,
            min_excitation=self.min_excitation,
            absolute_points=self.absolute_points,
            gate=None if self.outlier_ratio is None else GateSettings(ratio=self.outlier_ratio),
            bounds=self.bounds,
        )


def settings_json(settings: ControllerSettings) -> str:
    """Settings as JSON (floats written with ``repr``, so they read back exactly)."""
    values = {}
    for f in fields(settings):
        value = getattr(settings, f.name)
        if f.name == "bounds" and value is not None:
            value = [np.asarray(v, dtype=float).tolist() for v in value]
        elif isinstance(value, np.ndarray | list | tuple):
            value = np.asarray(value, dtype=float).tolist()
        values[f.name] = value
    return json.dumps(values, sort_keys=True)


def settings_from_json(text: str) -> ControllerSettings:
    values = json.loads(text)
    known = {f.name for f in fields(ControllerSettings)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidArgument("settings", f"unknown settings {unknown}; known: {sorted(known)}")
    if values.get("bounds") is not None:
        values["bounds"] = tuple(np.asarray(v) for v in values["bounds"])
    return ControllerSettings(**values)
