r"""Identification from a measurement log: the learning law alone, and batch least squares.

Two estimators run on the same data (:class:`~adaptkin.io.logs.MeasurementLog`):

* **Streaming** (:class:`~adaptkin.calibration.streaming.LearningLawEstimator`): the
  controller's estimator (:class:`~adaptkin.estimation.estimator.Estimator`) without a
  controller in the loop: windows ``(W_i, X_i)`` of eqs. (12)-(13) through the outlier gate, and
  the end sample of each accepted window as an absolute point, into the information sum
  (default) or the paper's history stack; update law (11) without its tracking term.
* **Batch**: robust least squares on the well-determined subspace
  (:func:`~adaptkin.calibration.batch.subspace_fit`) on (a) the same candidate windows,
  ``X_i - W_i phi_0 = W_i dphi``, to check the streaming estimate, and (b) the absolute
  positions, ``x_k - x_nominal(q_k) = Y(q_k) dphi`` [m], which also see the base translation that
  window differences cannot see. (b) is the calibrated model.

Identifiability: a parameter whose support ``||V_r[k, :]||``
(:class:`~adaptkin.calibration.batch.SubspaceFit`) reaches :data:`DETERMINED` is determined on
its own, one below :data:`UNSUPPORTED` not at all, one in between only in combination with
others; :func:`joint_hints` says which logged joints would excite it.

Held-out check on another measured log: :mod:`adaptkin.calibration.log_validation`
(``validate_on_log``, ``log_position_errors``, ``rms``; re-exported here).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from adaptkin.calibration.batch import (
    StackedRows,
    SubspaceFit,
    fit_rows,
    prefer,
    priority_map,
)
from adaptkin.calibration.identify_settings import IdentifySettings
from adaptkin.calibration.log_validation import (
    full_configurations,
    log_position_errors,
    rms,
    validate_on_log,
)
from adaptkin.calibration.result_checks import (
    check_sample_count,
    nominal_positions,
    result_warnings,
)
from adaptkin.calibration.streaming import LearningLawEstimator
from adaptkin.estimation.windows import window_for_period
from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.batch_regressor import BatchRegressor
from adaptkin.model.branches import BranchMotion, branch_keys, off_branch_motion
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = [
    "DETERMINED",
    "UNSUPPORTED",
    "Identification",
    "IdentifySettings",
    "full_configurations",
    "identify_from_log",
    "joint_hints",
    "log_position_errors",
    "rms",
    "stacked_positions",
    "validate_on_log",
    "with_log_window",
]

#: Support above which a parameter counts as determined on its own.
DETERMINED = 1.0 - 1e-6
#: Support below which a parameter counts as not identified at all.
UNSUPPORTED = 1e-3


def joint_hints(
    regressor: KinematicRegressor, log_q: np.ndarray, names: list[str], min_range: float = 0.2
) -> dict[str, str]:
    """For each named parameter, which logged joints would excite it, or why none can.

    A translation parameter of joint ``P``'s frame changes the measured position only through
    the rotations of the joints above ``P`` (it enters ``W`` through them), or as a constant
    offset (seen only in absolute positions).
    """
    robot, task, parameters = regressor.robot, regressor.task, regressor.parameters
    model = robot.model
    ranges = np.ptp(log_q, axis=0) if len(log_q) else np.zeros(task.n_joints)
    hints = {}
    for name in names:
        parameter = parameters.parameters[parameters.index(name)]
        above = set(int(j) for j in model.supports[parameter.parent_joint][1:])
        movers = [
            (joint, ranges[k])
            for k, joint in enumerate(task.joints)
            if robot.joint_id(joint) in above
        ]
        still = [j for j, r in movers if r < min_range]
        if not movers:
            hints[name] = (
                "no logged joint rotates it: it is a constant offset (visible only in absolute "
                "positions, together with every other offset above the first moving joint)"
            )
        elif still:
            hints[name] = f"move {', '.join(still)} further (range < {min_range} rad in the log)"
        else:
            hints[name] = (
                "structurally tied to other parameters (e.g. translations along parallel joint "
                "axes); only their combination is determined: keep one at nominal or deselect it"
            )
    return hints


@dataclass
class Identification:
    """Everything identification from a log produces (see :func:`identify_from_log`); also
    ``off_branch``, the end links off the measured branch that the calibration moves
    (:mod:`adaptkin.model.branches`), and ``warnings`` (:mod:`adaptkin.calibration.result_checks`).

    ``times``, ``phi_history`` and ``lambda_history`` follow the streaming estimate at up to
    2 000 samples spread evenly over the log (every sample of a shorter log), and the last.
    """

    parameters: ParameterSet
    times: np.ndarray
    phi_history: np.ndarray
    lambda_history: np.ndarray
    streaming: np.ndarray
    streaming_projected: np.ndarray
    streaming_std: np.ndarray
    streaming_completed: np.ndarray
    windows_fit: SubspaceFit
    absolute_fit: SubspaceFit
    estimator: LearningLawEstimator
    samples: int
    missing: int
    hints: dict[str, str]
    agreement: np.ndarray
    off_branch: list[BranchMotion] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def calibrated(self) -> np.ndarray:
        """The calibrated parameters: the robust batch fit on absolute positions."""
        return self.absolute_fit.phi

    def status(self, fit: SubspaceFit) -> list[str]:
        """Per parameter: ``determined``, ``combination`` or ``not identified``."""
        return [
            "determined"
            if s >= DETERMINED
            else "not identified"
            if s < UNSUPPORTED
            else "combination"
            for s in fit.support
        ]

    def summary(self) -> dict[str, Any]:
        """JSON-ready results."""
        names = self.parameters.names

        def fit_dict(fit: SubspaceFit) -> dict[str, Any]:
            return {
                "phi": fit.phi.tolist(),
                "std": fit.std.tolist(),
                "support": fit.support.tolist(),
                "status": self.status(fit),
                "rank": fit.rank,
                "sigma": fit.sigma,
                "observations": int(fit.keep.size),
                "rejected": int((~fit.keep).sum()),
                "singular_values": fit.singular_values.tolist(),
            }

        return {
            "param_names": names,
            "nominal": self.parameters.nominal.tolist(),
            "samples": self.samples,
            "missing_measurements": self.missing,
            "batch_absolute": fit_dict(self.absolute_fit),
            "batch_windows": fit_dict(self.windows_fit),
            "streaming": {
                "phi": self.streaming.tolist(),
                "phi_projected": self.streaming_projected.tolist(),
                "std": self.streaming_std.tolist(),
                "phi_completed": self.streaming_completed.tolist(),
                "stack_points": len(self.estimator.stack),
                "lambda_min": self.estimator.stack.lambda_min,
                "candidate_windows": self.estimator.candidate_count,
                "gate_rejected": self.estimator.gate.rejected,
            },
            "agreement_z": self.agreement.tolist(),
            "agreement_max_z": float(np.max(self.agreement)) if self.agreement.size else 0.0,
            "hints": self.hints,
            "off_branch": [m.to_dict() for m in self.off_branch],
            "warnings": self.warnings,
        }


def stacked_positions(
    regressor: KinematicRegressor, log: MeasurementLog, q_full: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``Y`` (K, m, p) and ``x_nominal`` (K, m) at every sample."""
    K = len(log)
    m, p = regressor.task.dim, len(regressor.parameters)
    Y = np.zeros((K, m, p))
    x_nom = np.zeros((K, m))
    for k in range(K):
        kin = regressor.evaluate(q_full[k])
        Y[k], x_nom[k] = kin.Y, kin.x_nominal
    return Y, x_nom


def with_log_window(settings: IdentifySettings, log: MeasurementLog) -> IdentifySettings:
    """``settings`` with the window lengthened to two median sample periods of ``log`` when it
    is shorter (:func:`adaptkin.estimation.windows.window_for_period`): a slow log forms
    windows."""
    period = float(np.median(np.diff(log.t))) if len(log) > 1 else float("nan")
    window = window_for_period(settings.window, period)
    return settings if window == settings.window else replace(settings, window=window)


def identify_from_log(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    log: MeasurementLog,
    settings: IdentifySettings | None = None,
    strict: bool = False,
) -> Identification:
    """Run the streaming estimator and both batch fits over a log.

    Args:
        robot: Nominal robot.
        parameters: Parameters to identify.
        task: Frame, measured axes (position rows carry the information) and logged joints;
            build it with ``Task.create(..., square=False)``.
        log: The measurements; must contain the task's joints and axes.
        settings: Windows, stack, robust rules; the window is lengthened to two median sample
            periods of a slower log (:func:`with_log_window`).
        strict: Raise :class:`NotIdentifiable` when any parameter is not determined on its own
            by the absolute-position data (default: estimate the determined combinations, keep
            the rest at nominal, and report it).

    Raises:
        NotIdentifiable: Nothing is determined, too few samples for what is
            (:mod:`adaptkin.calibration.result_checks`), or (``strict``) some parameter is not.
        InvalidArgument: The log lacks the task's joints or axes.
    """
    settings = with_log_window(settings or IdentifySettings(), log)
    for joint in task.joints:
        if joint not in log.joints:
            raise InvalidArgument("log", f"has no column for joint {joint!r}: {log.joints}")
    missing_axes = [a for a in task.axes if a not in log.axes]
    if missing_axes:
        raise InvalidArgument("log", f"has no measurement columns {missing_axes}: {log.axes}")
    x = log.x[:, [log.axes.index(a) for a in task.axes]]
    regressor = KinematicRegressor(robot, parameters, task)
    q_full = full_configurations(task, log, robot)
    phi0 = parameters.nominal.copy()
    p = len(parameters)
    pos = task.position_rows

    # streaming: learning law alone, compiled over the whole log (Y, c chunk by chunk)
    K = len(log)
    estimator = LearningLawEstimator(regressor, settings)
    history_at, history, lambdas = estimator.observe_log(log.t, x, q_full)
    batch = BatchRegressor(regressor)  # Y, c again where the batch fits need them

    # batch on the same candidate windows
    logged = log.q[:, [log.joints.index(j) for j in task.joints]]
    assert estimator.window_rows is not None  # set by observe_log
    ends, starts, _ = estimator.window_rows
    if not len(ends) and (not len(logged) or np.ptp(logged, axis=0).max() < 1e-9):
        raise NotIdentifiable(
            f"no window of {settings.window} s shows motion in the log",
            parameters.names,
            hint=f"move the joints {', '.join(task.joints)}",
        )
    if len(ends):

        def window_rows(b: slice | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            _, Y_end, c_end = batch.evaluate_many(q_full[ends[b]])
            _, Y_start, c_start = batch.evaluate_many(q_full[starts[b]])
            W = Y_end[:, pos] - Y_start[:, pos]  # (G_b, mp, p)
            X = (x[ends[b]] - c_end)[:, pos] - (x[starts[b]] - c_start)[:, pos]
            return W.reshape(-1, p), (X - W @ phi0).ravel()

        windows_fit = fit_rows(
            StackedRows(len(ends), len(pos), p, window_rows),
            phi0,
            settings.rcond,
            settings.outlier_threshold,
        )
    else:  # the joints move, but the selection does not change the windows (constant offsets)
        windows_fit = SubspaceFit(
            phi=phi0.copy(),
            cov=np.zeros((p, p)),
            std=np.zeros(p),
            basis=np.zeros((p, 0)),
            singular_values=np.zeros(0),
            support=np.zeros(p),
            sigma=float("nan"),
            keep=np.zeros(0, dtype=bool),
        )

    # batch on absolute positions
    measured = np.flatnonzero(np.all(np.isfinite(x), axis=1))

    def absolute_rows(b: slice | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows = measured[b]
        x_nom, Y_rows, _ = batch.evaluate_many(q_full[rows])
        return Y_rows[:, pos].reshape(-1, p), (x[rows] - x_nom)[:, pos].ravel()

    hints = joint_hints(regressor, logged, parameters.names)
    absolute_source = StackedRows(len(measured), len(pos), p, absolute_rows)
    absolute_fit = fit_rows(
        absolute_source,
        phi0,
        settings.rcond,
        settings.outlier_threshold,
        names=parameters.names,
        hint="; ".join(f"{n}: {h}" for n, h in hints.items() if h),
    )
    check_sample_count(len(measured), len(pos), absolute_fit.rank)
    # on a tree, what the data leave free is used to keep shared parameters at nominal
    keys = branch_keys(robot, parameters.parameters, task.frame)
    absolute_fit = prefer(absolute_fit, phi0, keys)
    windows_fit = prefer(windows_fit, phi0, keys) if windows_fit.rank else windows_fit
    # the streaming estimate (windows and absolute points, the one estimator) on the
    # directions the absolute positions determine, with its uncertainty
    Va = absolute_fit.basis
    streaming = estimator.phi_hat.copy()
    P = priority_map(Va, keys)
    projected = phi0 + P @ (streaming - phi0)
    S_r = Va.T @ estimator.stack.S @ Va
    if Va.shape[1] and np.linalg.matrix_rank(S_r) == Va.shape[1]:
        cov_s = P @ Va @ (absolute_fit.sigma**2 * np.linalg.inv(S_r)) @ Va.T @ P.T
        streaming_std = np.sqrt(np.maximum(np.diag(cov_s), 0.0))
    else:
        streaming_std = np.full(p, np.inf)
    combined = np.sqrt(streaming_std**2 + absolute_fit.std**2)
    determined = absolute_fit.support >= DETERMINED
    with np.errstate(divide="ignore", invalid="ignore"):
        agreement = np.abs(projected - absolute_fit.phi)[determined] / combined[determined]
    completed = projected

    not_determined = [
        n for n, sup in zip(parameters.names, absolute_fit.support, strict=True) if sup < DETERMINED
    ]
    hints = joint_hints(
        regressor, log.q[:, [log.joints.index(j) for j in task.joints]], not_determined
    )
    if strict and not_determined:
        grouped: dict[str, list[str]] = {}
        for name, text in hints.items():  # one line per distinct hint, not per parameter
            grouped.setdefault(text, []).append(name)
        raise NotIdentifiable(
            f"the log does not determine {len(not_determined)} of {p} selected parameters on "
            "their own",
            not_determined,
            hint="; ".join(
                f"{', '.join(names[:4])}{f' (+{len(names) - 4})' if len(names) > 4 else ''}: {text}"
                for text, names in grouped.items()
            ),
        )
    # residuals of the absolute fit on every measured sample, block by block (large logs)
    step = absolute_fit.phi - phi0
    absolute_residuals = np.concatenate(
        [y_b - A_b @ step for A_b, y_b in map(absolute_source.block, absolute_source.slices())]
        or [np.zeros(0)]
    )
    return Identification(
        parameters=parameters,
        times=log.t[history_at].copy(),
        phi_history=history,
        lambda_history=lambdas,
        streaming=streaming,
        streaming_projected=projected,
        streaming_std=streaming_std,
        streaming_completed=completed,
        windows_fit=windows_fit,
        absolute_fit=absolute_fit,
        estimator=estimator,
        samples=K,
        missing=K - len(measured),
        hints=hints,
        agreement=agreement,
        off_branch=off_branch_motion(robot, parameters.apply(robot, absolute_fit.phi), task.frame),
        warnings=result_warnings(
            absolute_fit, absolute_residuals, log, task, nominal_positions(robot, task, q_full)
        ),  # fmt: skip
    )
