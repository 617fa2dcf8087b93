r"""Identification from a measurement log: the learning law alone, and batch least squares.

Two estimators run on the same data (:class:`~adaptkin.io.logs.MeasurementLog`):

* **Streaming** (:class:`LearningLawEstimator`): the learning law of the paper without a
  controller in the loop, on the information sum of all windows (default) or the paper's
  history stack. Windows ``W_i = Y(q(t_i)) - Y(q(t_i - dt_w))``,
  ``X_i = (x - c)(t_i) - (x - c)(t_i - dt_w)`` (eqs. (12)-(13), positions only, so ``X_i = W_i
  phi`` exactly up to noise) are screened by :class:`~adaptkin.estimation.robust.ResidualGate` and
  offered
  to the sum or stack; between samples the learning law
  ``phihat_dot = k_cl Gamma sum_i W_i^T (X_i - W_i phihat)`` is stepped implicitly,
  ``(I + h k_cl Gamma S) phihat+ = phihat + h k_cl Gamma b``. No ``tau`` is needed, so the task
  need not be square: any logged joints, any measured axes.
* **Batch**: least squares with residual-based rejection
(:func:`~adaptkin.estimation.robust.robust_lstsq`)
  on (a) the same candidate windows, ``X_i - W_i phi_0 = W_i dphi``, to check the streaming
  estimate, and (b) the absolute positions, ``x_k - x_nominal(q_k) = Y(q_k) dphi``, which also see
  the base translation that window differences cannot see. (b) is the calibrated model.

Identifiability: the stacked regressor ``A`` (windows or positions) is decomposed,
``A = U diag(s) V^T``; directions with ``s_j > rcond s_1`` are *well determined*, ``V_r`` their
basis. The estimate is ``phi = phi_0 + V_r z`` (the rest stays at nominal), with covariance
``sigma^2 V_r (V_r^T A^T A V_r)^-1 V_r^T`` and ``sigma`` the residual standard deviation. The
*support* of parameter ``k`` is ``||V_r[k, :]||``: 1 when it is determined on its own, 0 when
the data say nothing about it, in between when only a combination with others is determined.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.estimation.history_stack import HistoryStack, InformationSum
from adaptkin.estimation.laws import update_law_step
from adaptkin.estimation.robust import GateSettings, ResidualGate, robust_lstsq
from adaptkin.estimation.windows import WindowBuffer
from adaptkin.exceptions import InvalidArgument, LogFormatError, NotIdentifiable
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

#: Support above which a parameter counts as determined on its own.
DETERMINED = 1.0 - 1e-6
#: Support below which a parameter counts as not identified at all.
UNSUPPORTED = 1e-3


@dataclass(frozen=True)
class IdentifySettings:
    """Choices for identification from logs.

    Attributes:
        window: Window ``dt_w`` [s]. Logs are sampled at 100-1000 Hz with 0.1 mm-class noise; the
            signal of ``X_i`` grows with the window and its noise does not, so logs use longer
            windows than the control loop: 0.2 s.
        record_interval: Time between candidate windows [s]; longer than ``window`` so that
            successive windows share no sample (independent noise): 0.25 s.
        max_window_ratio: Skip a window whose span exceeds this times ``window`` (gaps).
        stack_size: History stack size N with ``information="stack"``: 100.
        information: ``"sum"`` (default): every accepted window is summed into the learning
            term's ``S``, ``b`` (:class:`~adaptkin.estimation.history_stack.InformationSum`), so the
            streaming estimate is least squares over all windows so far; ``"stack"``: the
            paper's history stack of ``stack_size`` points. The stack maximises
            ``lambda_min(S)``, which is round-off when parameters the windows cannot see are
            selected (the full chain: the base translation), so its choice of points, and the
            streaming estimate, then depend on rounding.
        learning_gain: ``k_cl``.
        adaptation_gain: ``Gamma`` (scalar).
        min_excitation: Smallest ``||W_i||_F`` recorded.
        gate: Robust rule for the stack.
        outlier_threshold: Batch rejection threshold, in robust standard deviations (MAD).
        rcond: Relative singular-value cut-off of the well-determined subspace.
    """

    window: float = 0.2
    record_interval: float = 0.25
    max_window_ratio: float = 3.0
    stack_size: int = 100
    information: str = "sum"
    learning_gain: float = 1e4
    adaptation_gain: float = 0.5
    min_excitation: float = 1e-3
    gate: GateSettings = field(default_factory=GateSettings)
    outlier_threshold: float = 5.0
    rcond: float = 1e-3

    def __post_init__(self) -> None:
        if not (self.window > 0 and self.record_interval >= 0 and self.max_window_ratio >= 1):
            raise InvalidArgument("settings", "need window > 0, record_interval >= 0, ratio >= 1")
        if not 0 < self.rcond < 1:
            raise InvalidArgument("rcond", f"must be in (0, 1), got {self.rcond}")
        if self.information not in ("sum", "stack"):
            raise InvalidArgument(
                "information", f"must be 'sum' or 'stack', got {self.information!r}"
            )


class LearningLawEstimator:
    """Streaming history-stack estimator without a controller (learning law alone).

    Call :meth:`observe` once per sample. Missing measurements (NaN in ``x``) are skipped.

    Args:
        regressor: Regressor of the nominal robot, parameters and (possibly non-square) task.
        settings: Windows, stack and gains.
        phi_initial: Initial estimate (p,) [m]; default nominal.
    """

    def __init__(
        self,
        regressor: KinematicRegressor,
        settings: IdentifySettings | None = None,
        phi_initial: np.ndarray | None = None,
    ) -> None:
        self.regressor = regressor
        self.settings = settings or IdentifySettings()
        parameters = regressor.parameters
        m, p = regressor.task.dim, len(parameters)
        initial = parameters.nominal if phi_initial is None else phi_initial
        self.phi_hat = parameters.check(initial, "phi_initial").copy()
        s = self.settings
        self.stack: HistoryStack | InformationSum = (
            InformationSum(p, m, s.min_excitation)
            if s.information == "sum"
            else HistoryStack(s.stack_size, p, m, s.min_excitation)
        )
        self._gamma = np.full(p, self.settings.adaptation_gain)
        self._no_W, self._no_e = np.zeros((m, p)), np.zeros(m)
        self.gate = ResidualGate(self.settings.gate)
        self._windows = WindowBuffer(s.window, s.record_interval, s.max_window_ratio)
        self._last_t: float | None = None
        #: Every candidate window: (t_end, W, X, accepted by the gate).
        self.candidates: list[tuple[float, np.ndarray, np.ndarray, bool]] = []

    def observe(self, t: float, q_full: np.ndarray, x: np.ndarray) -> None:
        """Take one sample: time [s], full configuration (nq,), measurement (m,) (NaN: missing).

        Raises:
            InvalidArgument: Non-finite or non-increasing time, wrong shapes, non-finite ``q``
                (the estimator is left as it was).
        """
        t = float(t)
        if not np.isfinite(t):
            raise InvalidArgument("t", f"time must be finite, got {t}")
        if self._last_t is not None and t <= self._last_t:
            raise InvalidArgument("t", f"time must increase: {t} after {self._last_t}")
        q_full = self.regressor.robot.check_configuration(q_full, "q_full")
        x = np.asarray(x, dtype=float)
        if x.shape != (self.regressor.task.dim,):
            raise InvalidArgument(
                "x", f"expected {self.regressor.task.dim} values, got shape {x.shape}"
            )
        if np.all(np.isfinite(x)):
            kin = self.regressor.evaluate(q_full)
            self._offer(t, kin.Y, x - kin.c)
        if self._last_t is not None:
            # update law (11) without the tracking term (no controller in the loop)
            self.phi_hat = update_law_step(
                self.phi_hat,
                t - self._last_t,
                self._gamma,
                self._no_W,
                self._no_e,
                self.settings.learning_gain,
                self.stack.S,
                self.stack.b,
            )
        self._last_t = t

    def _offer(self, t: float, Y: np.ndarray, x_net: np.ndarray) -> None:
        due = self._windows.push(t, x_net, Y)
        if due is None:
            return
        start, end = due
        W, X = end.Y - start.Y, end.x_net - start.x_net
        if np.linalg.norm(W) < self.settings.min_excitation:
            return
        accepted = self.gate.accept(float(np.linalg.norm(X - W @ self.phi_hat)))
        self.candidates.append((t, W, X, accepted))
        if accepted:
            self.stack.consider(W, X, t)


@dataclass
class SubspaceFit:
    """A least-squares estimate restricted to the well-determined subspace.

    Attributes:
        phi: Estimate (p,) [m]; nominal along directions the data do not determine.
        cov: Covariance (p, p) [m^2].
        std: Standard deviations (p,) [m] (of the estimate; see ``support``).
        basis: ``V_r`` (p, r), orthonormal basis of the determined directions.
        singular_values: All singular values of the stacked regressor.
        support: ``||V_r[k, :]||`` per parameter (1: determined alone, 0: not at all).
        sigma: Residual standard deviation per row [m].
        keep: Mask of the observations kept by the robust rule.
    """

    phi: np.ndarray
    cov: np.ndarray
    std: np.ndarray
    basis: np.ndarray
    singular_values: np.ndarray
    support: np.ndarray
    sigma: float
    keep: np.ndarray

    @property
    def rank(self) -> int:
        return int(self.basis.shape[1])


def subspace_fit(
    A: np.ndarray,
    y: np.ndarray,
    phi0: np.ndarray,
    group: int,
    rcond: float,
    threshold: float,
    basis: np.ndarray | None = None,
    names: Sequence[str] = (),
    hint: str = "",
) -> SubspaceFit:
    """Robust least squares ``A dphi = y`` on the well-determined directions of ``A``.

    Args:
        A: Stacked regressor (G * group, p).
        y: Stacked data (G * group,), net of the nominal prediction.
        phi0: Nominal values (p,).
        group: Rows per observation (the task axes).
        rcond: Keep directions with ``s_j > rcond * s_1``.
        threshold: Robust rejection threshold (MADs).
        basis: Use these directions instead of the SVD's (p, r).
        names: Parameter names, for the error when nothing can be determined.
        hint: What to do about it (e.g. which joints to move).

    Raises:
        NotIdentifiable: No direction is determined, or too few samples are left after the
            robust rejection to determine the kept directions.
    """
    singular = np.linalg.svd(A, compute_uv=False)
    if basis is None:
        _, s, Vt = np.linalg.svd(A, full_matrices=False)
        r = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
        basis = Vt[:r].T
    p = A.shape[1]
    if basis.shape[1] == 0:
        raise NotIdentifiable(
            "the data determine no combination of the selected parameters", names, hint
        )
    Ar = A @ basis
    fit = robust_lstsq(Ar, y, group, threshold)
    rows = np.repeat(fit.keep, group)
    information = Ar[rows].T @ Ar[rows]
    if np.linalg.matrix_rank(information) < basis.shape[1]:
        raise NotIdentifiable(
            f"only {int(fit.keep.sum())} samples are left after rejecting outliers, too few to "
            f"determine {basis.shape[1]} directions",
            names,
            "record a longer, richer motion",
        )
    cov_z = fit.sigma**2 * np.linalg.inv(information)
    cov = basis @ cov_z @ basis.T
    return SubspaceFit(
        phi=phi0 + basis @ fit.z,
        cov=cov,
        std=np.sqrt(np.maximum(np.diag(cov), 0.0)),
        basis=basis,
        singular_values=singular,
        support=np.linalg.norm(basis, axis=1) if p else np.zeros(0),
        sigma=fit.sigma,
        keep=fit.keep,
    )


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
    """Everything identification from a log produces (see :func:`identify_from_log`)."""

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
                "candidate_windows": len(self.estimator.candidates),
                "gate_rejected": self.estimator.gate.rejected,
            },
            "agreement_z": self.agreement.tolist(),
            "agreement_max_z": float(np.max(self.agreement)) if self.agreement.size else 0.0,
            "hints": self.hints,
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


def full_configurations(task: Task, log: MeasurementLog) -> np.ndarray:
    """Full configurations (K, nq) from the log's joints (others locked at ``task.q_locked``)."""
    order = [log.joints.index(j) for j in task.joints]
    q = np.repeat(task.q_locked[None, :], len(log), axis=0)
    q[:, list(task.q_indices)] = log.q[:, order]
    return q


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
        settings: Windows, stack, robust rules.
        strict: Raise :class:`NotIdentifiable` when any parameter is not determined on its own
            by the absolute-position data (default: estimate the determined combinations, keep
            the rest at nominal, and report it).

    Raises:
        NotIdentifiable: Nothing is determined, or (``strict``) some parameter is not.
        InvalidArgument: The log lacks the task's joints or axes.
    """
    settings = settings or IdentifySettings()
    for joint in task.joints:
        if joint not in log.joints:
            raise InvalidArgument("log", f"has no column for joint {joint!r}: {log.joints}")
    missing_axes = [a for a in task.axes if a not in log.axes]
    if missing_axes:
        raise InvalidArgument("log", f"has no measurement columns {missing_axes}: {log.axes}")
    x = log.x[:, [log.axes.index(a) for a in task.axes]]
    regressor = KinematicRegressor(robot, parameters, task)
    q_full = full_configurations(task, log)
    phi0 = parameters.nominal.copy()
    p = len(parameters)
    pos = task.position_rows

    # streaming: learning law alone
    estimator = LearningLawEstimator(regressor, settings)
    K = len(log)
    history = np.zeros((K, p))
    lambdas = np.zeros(K)
    for k in range(K):
        estimator.observe(float(log.t[k]), q_full[k], x[k])
        history[k] = estimator.phi_hat
        lambdas[k] = estimator.stack.lambda_min

    # batch on the same candidate windows
    logged = log.q[:, [log.joints.index(j) for j in task.joints]]
    if not estimator.candidates and (not len(logged) or np.ptp(logged, axis=0).max() < 1e-9):
        raise NotIdentifiable(
            f"no window of {settings.window} s shows motion in the log",
            parameters.names,
            hint=f"move the joints {', '.join(task.joints)}",
        )
    if estimator.candidates:
        Wc = np.array([c[1][pos] for c in estimator.candidates])  # (G, mp, p)
        Xc = np.array([c[2][pos] for c in estimator.candidates])
        windows_fit = subspace_fit(
            Wc.reshape(-1, p),
            (Xc - Wc @ phi0).ravel(),
            phi0,
            len(pos),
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
    measured = np.all(np.isfinite(x), axis=1)
    Y, x_nom = stacked_positions(regressor, log, q_full)
    Ya, ya = Y[measured][:, pos], (x - x_nom)[measured][:, pos]
    hints = joint_hints(regressor, logged, parameters.names)
    absolute_fit = subspace_fit(
        Ya.reshape(-1, p),
        ya.ravel(),
        phi0,
        len(pos),
        settings.rcond,
        settings.outlier_threshold,
        names=parameters.names,
        hint="; ".join(f"{n}: {h}" for n, h in hints.items() if h),
    )

    # the streaming estimate on the windows' determined directions, with its uncertainty
    Vw = windows_fit.basis
    streaming = estimator.phi_hat.copy()
    projected = phi0 + Vw @ (Vw.T @ (streaming - phi0))
    S_r = Vw.T @ estimator.stack.S @ Vw
    if Vw.shape[1] and np.linalg.matrix_rank(S_r) == Vw.shape[1]:
        cov_s = Vw @ (windows_fit.sigma**2 * np.linalg.inv(S_r)) @ Vw.T
        streaming_std = np.sqrt(np.maximum(np.diag(cov_s), 0.0))
    else:
        streaming_std = np.full(p, np.inf)
    combined = np.sqrt(streaming_std**2 + windows_fit.std**2)
    determined = windows_fit.support >= DETERMINED
    with np.errstate(divide="ignore", invalid="ignore"):
        agreement = np.abs(projected - windows_fit.phi)[determined] / combined[determined]

    # complete it with what only absolute positions see
    P = np.eye(p) - Vw @ Vw.T
    U, s, _ = np.linalg.svd(P @ absolute_fit.basis, full_matrices=False)
    extra = U[:, s > 1e-6]
    completed = projected.copy()
    if extra.shape[1]:
        y_rest = ya.ravel() - Ya.reshape(-1, p) @ (projected - phi0)
        fit = robust_lstsq(Ya.reshape(-1, p) @ extra, y_rest, len(pos), settings.outlier_threshold)
        completed = projected + extra @ fit.z

    not_determined = [
        n for n, sup in zip(parameters.names, absolute_fit.support, strict=True) if sup < DETERMINED
    ]
    hints = joint_hints(
        regressor, log.q[:, [log.joints.index(j) for j in task.joints]], not_determined
    )
    if strict and not_determined:
        raise NotIdentifiable(
            "the log does not determine every selected parameter on its own",
            not_determined,
            hint="; ".join(f"{n}: {h}" for n, h in hints.items()),
        )
    return Identification(
        parameters=parameters,
        times=log.t.copy(),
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
        missing=int((~measured).sum()),
        hints=hints,
        agreement=agreement,
    )


def position_errors(
    robot: Robot, parameters: ParameterSet, task: Task, phi: np.ndarray, log: MeasurementLog
) -> np.ndarray:
    """Norm of ``x_measured - x_model(q)`` on the position axes at each measured sample [m]."""
    model_robot = parameters.apply(robot, phi)
    twin = ParameterSet(model_robot, parameters.names)
    regressor = KinematicRegressor(model_robot, twin, task)
    q_full = full_configurations(task, log)
    pos = task.position_rows
    x = log.x[:, [log.axes.index(a) for a in task.axes]]
    errors = []
    for k in np.flatnonzero(np.all(np.isfinite(x), axis=1)):
        x_model = regressor.evaluate(q_full[k]).x_nominal
        errors.append(np.linalg.norm((x[k] - x_model)[pos]))
    return np.array(errors)


def rms(values: np.ndarray) -> float:
    """Root mean square [same unit]."""
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else float("nan")


def validate(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    models: dict[str, np.ndarray],
    log: MeasurementLog,
) -> dict[str, dict[str, float]]:
    """Position RMS and max error [m] of each model on a held-out log (measured samples)."""
    result = {}
    for name, phi in models.items():
        errors = position_errors(robot, parameters, task, phi, log)
        if not len(errors):
            raise LogFormatError(
                str(log.path or "held-out log"),
                [f"no sample with a measurement of {','.join(task.axes)} to validate on"],
            )
        result[name] = {"rms": rms(errors), "max": float(errors.max()), "samples": len(errors)}
    return result


def write_identification(
    ident: Identification,
    robot: Robot,
    task: Task,
    out: Path,
    urdf_source: Path | None,
    validation: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """Write ``estimates.npz``, ``results.json``, ``calibrated.urdf`` and ``report.md``.

    Returns:
        The dict written as ``results.json``.
    """
    out.mkdir(parents=True, exist_ok=True)
    parameters = ident.parameters
    np.savez_compressed(
        out / "estimates.npz",
        t=ident.times,
        phi_hat=ident.phi_history,
        lambda_min=ident.lambda_history,
        param_names=np.array(parameters.names, dtype=str),
        phi_batch_absolute=ident.absolute_fit.phi,
        std_batch_absolute=ident.absolute_fit.std,
        phi_batch_windows=ident.windows_fit.phi,
        std_batch_windows=ident.windows_fit.std,
    )
    summary = ident.summary()
    summary["frame"], summary["axes"], summary["joints"] = task.frame, task.axes, task.joints
    if validation is not None:
        summary["validation"] = validation
    if urdf_source is not None:
        from adaptkin.calibration.urdf_export import write_calibrated_urdf

        for name, phi in (
            ("calibrated.urdf", ident.calibrated),
            ("calibrated_streaming.urdf", ident.streaming_completed),
        ):
            model = parameters.apply(robot, phi).model
            origins = {j: [float(v) for v in xyz] for j, xyz in parameters.origins(model).items()}
            write_calibrated_urdf(urdf_source, out / name, origins)
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    (out / "report.md").write_text(report_text(ident, summary))
    return summary


def report_text(ident: Identification, summary: dict[str, Any]) -> str:
    """A markdown report of an identification."""
    a, w = ident.absolute_fit, ident.windows_fit
    names = ident.parameters.names
    lines = [
        "# adaptkin identification report",
        "",
        f"Frame `{summary['frame']}`, axes {','.join(summary['axes'])}, joints "
        f"{', '.join(summary['joints'])}.",
        f"{ident.samples} samples, {ident.missing} without measurement; "
        f"{int((~a.keep).sum())} rejected as outliers by the absolute fit (> 5 MAD).",
        f"Windows: {len(ident.estimator.candidates)} candidates, "
        f"{ident.estimator.gate.rejected} rejected by the stack's gate, "
        f"{int((~w.keep).sum())} by the batch window fit; stack holds "
        f"{len(ident.estimator.stack)} points.",
        f"Determined directions: {a.rank} of {len(names)} from absolute positions, {w.rank} "
        "from window differences.",
        f"Residual std: {a.sigma * 1e3:.4f} mm (positions), "
        + (f"{w.sigma * 1e3:.4f} mm (windows)." if np.isfinite(w.sigma) else "n/a (no window)."),
        "",
        "| parameter | nominal [m] | calibrated [m] | std [mm] | streaming [m] | status |",
        "|---|---:|---:|---:|---:|---|",
    ]
    status = ident.status(a)
    for k, name in enumerate(names):
        lines.append(
            f"| {name} | {ident.parameters.nominal[k]:.6f} | {a.phi[k]:.6f} | "
            f"{a.std[k] * 1e3:.4f} | {ident.streaming_completed[k]:.6f} | {status[k]} |"
        )
    lines += [
        "",
        "Calibrated = robust batch least squares on absolute positions (`calibrated.urdf`); "
        "streaming = the learning law alone over the log, on the directions the windows "
        "determine, completed by the absolute fit where only absolute positions see "
        "(`calibrated_streaming.urdf`). Parameters marked *combination* are determined only "
        "together with others: their values are the minimum-change solution, and the std is "
        "that of this solution.",
        "",
        f"Streaming vs batch (windows), determined parameters: max |difference| / combined std "
        f"= {summary['agreement_max_z']:.2f}.",
    ]
    if ident.hints:
        lines += ["", "## Not determined on their own", ""]
        lines += [f"- `{n}`: {h}" for n, h in ident.hints.items()]
    if "validation" in summary:
        lines += [
            "",
            "## Held-out validation",
            "",
            "| model | RMS [mm] | max [mm] |",
            "|---|---:|---:|",
        ]
        for model, v in summary["validation"].items():
            lines.append(f"| {model} | {v['rms'] * 1e3:.4f} | {v['max'] * 1e3:.4f} |")
    return "\n".join(lines) + "\n"
