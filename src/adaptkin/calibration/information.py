r"""Predicted accuracy of a calibration before it is run: the information of the identified
combinations and what it says about held-out error.

A *measurement model* maps configurations to the Jacobian of what the sensor measures with
respect to the model's parameters, at a nominal (or current) estimate:

* :class:`TranslationJacobian`: the translation model ``x = Y(q) phi + c(q)``
  (:mod:`adaptkin.model.regressor`), exactly linear; ``A_k = Y(q_k)`` on the task's position
  rows [m/m];
* :class:`GeometricJacobian`: the full geometric model (:mod:`adaptkin.model.geometric_model`,
  presets ``translations``, ``offsets``, ``full``, with ``base`` and ``marker``) linearised at
  ``theta_L``: ``A_k = d(x, phi_R)/d theta`` at ``q_k`` [m/m, m/rad; rad/rad for orientation
  rows].

**Identified combinations.** Pivoted QR of the stacked Jacobian over a reference set of
configurations (columns scaled to unit norm, :func:`adaptkin.calibration.geometric_fit.
identifiable_columns`) chooses ``r`` columns ``I``; the others move with them and are kept at
nominal, so the estimated quantities are the combinations ``beta_I`` (as in
:mod:`adaptkin.calibration.identifiability`). Their information from a design ``D`` (a set of
static postures, or the samples of a trajectory, each measured once with independent Gaussian
noise of standard deviation ``sigma`` per position axis and ``sigma_R`` per orientation axis) is

.. math::  M(D) = \sum_{k \in D} A_{k,I}^T\, \Sigma^{-1} A_{k,I}, \qquad
    \Sigma = \mathrm{diag}(\sigma^2, \ldots, \sigma_R^2, \ldots),

the Fisher information of the linearised model; the covariance of the least-squares estimate
is ``P = M^{-1}`` (Gauss-Markov: exact for the translation model, to first order for the full
one), the predicted standard deviation of combination ``j`` is ``sqrt(P_jj)``, and the predicted
held-out position error over configurations ``q_1 .. q_H`` (not in ``D``) is

.. math::  e_{held} = \sqrt{ \frac{1}{H} \sum_{h=1}^{H} \mathrm{tr}(J_h P J_h^T) }, \qquad
    J_h = A_{h,I} \text{ (position rows)} [m],

the expected RMS over those configurations of the distance between the calibrated and the true
model's point (the model error alone; a measured held-out residual adds the held-out
measurements' own noise, ``sqrt(e_held^2 + m sigma^2)`` for ``m`` position axes). A design whose
``M`` is singular leaves some combination undetermined: its standard deviation and the held-out
error are infinite.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from adaptkin.calibration.geometric_directions import (
    identified_columns,
    pivot_keys,
    pivot_order,
    preference,
    visible,
)
from adaptkin.calibration.geometric_fit import identifiable_columns
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = [
    "AccuracyPrediction",
    "GeometricJacobian",
    "MeasurementJacobian",
    "TranslationJacobian",
    "fit_representatives",
    "information_blocks",
    "predict_accuracy",
    "structural_columns",
]

#: Default held-out configurations of a prediction.
HELD_OUT = 200


class MeasurementJacobian(Protocol):
    """What a prediction needs of a model: parameter names and units, the measured rows'
    Jacobian and the position rows' Jacobian at configurations."""

    names: list[str]
    units: list[str]
    orientation_rows: int

    def jacobians(self, Q: np.ndarray) -> np.ndarray:
        """``A`` (K, m, p) of the measured rows (positions first, then orientations)."""
        ...

    def position_jacobians(self, Q: np.ndarray) -> np.ndarray:
        """The position rows (K, m_p, p) [m per parameter unit]."""
        ...


class TranslationJacobian:
    """The translation model's regressor on the task's position rows.

    Args:
        robot: Nominal robot.
        parameters: The estimated parameters (e.g. the base parameters of
            :func:`adaptkin.calibration.identifiability.analyse`).
        task: Frame, axes (position rows are measured), joints, locked configuration.
    """

    orientation_rows = 0

    def __init__(self, robot: Robot, parameters: ParameterSet, task: Task) -> None:
        self.regressor = KinematicRegressor(robot, parameters, task)
        self.rows = list(task.position_rows)
        if not self.rows:
            raise InvalidArgument("task", f"axes {','.join(task.axes)} measure no position")
        self.names = list(parameters.names)
        self.units = ["m"] * len(self.names)

    def jacobians(self, Q: np.ndarray) -> np.ndarray:
        return self.position_jacobians(Q)

    def position_jacobians(self, Q: np.ndarray) -> np.ndarray:
        Q = np.asarray(Q, dtype=float)
        return np.array([self.regressor.evaluate(q).Y[self.rows] for q in Q]).reshape(
            len(Q), len(self.rows), len(self.names)
        )


class GeometricJacobian:
    """The full geometric model's Jacobian at ``theta`` (default: nominal, zero).

    Args:
        geometry: The model and its selected parameters.
        theta: Linearisation point (p,); the current estimate when known.
        orientation: Whether orientations are measured too (pose data: rows rx, ry, rz).
    """

    def __init__(
        self,
        geometry: GeometricModel,
        theta: np.ndarray | None = None,
        orientation: bool = False,
    ) -> None:
        self.geometry = geometry
        theta = np.zeros(geometry.size) if theta is None else geometry.check(theta)
        self.linearization = geometry.linearize(theta)
        self.orientation_rows = 3 if orientation else 0
        self.names = list(geometry.names)
        self.units = geometry.units()

    def jacobians(self, Q: np.ndarray) -> np.ndarray:
        _, _, Y = self.linearization.evaluate_many(np.asarray(Q, dtype=float))
        return Y[:, : 3 + self.orientation_rows]

    def position_jacobians(self, Q: np.ndarray) -> np.ndarray:
        _, _, Y = self.linearization.evaluate_many(np.asarray(Q, dtype=float))
        return Y[:, :3]


def structural_columns(A: np.ndarray, rcond: float = 1e-6) -> np.ndarray:
    """The identified columns (sorted) of a stack ``A`` (K, m, p) or (rows, p) over a reference
    set of configurations: pivoted QR of the unit-norm columns, pivots above ``rcond`` times the
    largest. Columns of norm below ``1e-9`` times the largest are round-off (a parameter that
    does not move the measured point) and never identified."""
    J = A.reshape(-1, A.shape[-1])
    norms = np.linalg.norm(J, axis=0)
    seen = np.flatnonzero(visible(norms))
    identified, _, _, _ = identifiable_columns(J[:, seen], rcond)
    return np.array(sorted(int(seen[k]) for k in identified), dtype=int)


def fit_representatives(
    model: MeasurementJacobian, A: np.ndarray, rcond: float = 1e-6, q: np.ndarray | None = None
) -> np.ndarray:
    """The identified columns (sorted) of a stack ``A`` (K, m, p) or (rows, p), each
    combination named by the parameter the batch fit would move for it: for the full
    geometric model, the pivoted QR with :func:`adaptkin.calibration.geometric_fit.
    fit_geometry`'s tie-breaking (:func:`~adaptkin.calibration.geometric_directions.
    preference`: base and marker before joint offsets before origins; the base and the marker
    first, then the measured branch's parameters, :func:`~adaptkin.calibration.
    geometric_directions.pivot_keys`; with the
    configurations ``q`` (K, nq) the stack is over, the rotations and offsets of joints still in
    them last, :func:`~adaptkin.calibration.geometric_directions.pivot_order`), so that
    a plan reports ``base.x`` where the fit estimates it, not an equal column such as the first
    joint origin's; for the translation model, :func:`structural_columns`. The weights (within
    1.5 % of each other) only break ties between columns that move the measurement alike, so
    the span is that of :func:`structural_columns` and predicted held-out errors do not depend
    on the choice (checked on the UR5 in ``tests/calibration/test_information.py``); the
    standard deviations are of the combinations so named."""
    if not isinstance(model, GeometricJacobian):
        return structural_columns(A, rcond)
    geometry = model.geometry
    J = A.reshape(-1, A.shape[-1])
    weights, keys = (preference(geometry), pivot_keys(geometry)) if q is None else pivot_order(
        geometry, np.asarray(q, dtype=float))  # fmt: skip
    chosen = identified_columns(J, rcond, weights, keys)
    return np.array(sorted(int(k) for k in chosen), dtype=int)


def information_blocks(
    A: np.ndarray,
    columns: np.ndarray,
    noise_std: float,
    orientation_noise: float | None = None,
    orientation_rows: int = 0,
) -> np.ndarray:
    r"""Whitened blocks ``Sigma^{-1/2} A_{k,I}`` (K, m, r): ``M = sum_k B_k^T B_k``.

    Args:
        A: Jacobians (K, m, p), position rows first.
        columns: The identified columns ``I``.
        noise_std: ``sigma`` per position axis [m], > 0.
        orientation_noise: ``sigma_R`` per orientation axis [rad] (needed with orientation
            rows).
        orientation_rows: How many of the last rows of ``A`` are orientations.
    """
    if not (np.isfinite(noise_std) and noise_std > 0):
        raise InvalidArgument("noise_std", f"must be finite and > 0 [m], got {noise_std}")
    m = A.shape[1]
    scale = np.full(m, 1.0 / noise_std)
    if orientation_rows:
        if orientation_noise is None or not (
            np.isfinite(orientation_noise) and orientation_noise > 0
        ):
            raise InvalidArgument(
                "orientation_noise", "orientation rows need a finite noise std > 0 [rad]"
            )
        scale[m - orientation_rows :] = 1.0 / orientation_noise
    return A[:, :, columns] * scale[None, :, None]


@dataclass(frozen=True)
class AccuracyPrediction:
    """The predicted accuracy of a design (module docstring).

    Attributes:
        names, units: The identified combinations (named after their base parameter).
        columns: Their indices in the model's parameter vector.
        unidentified: Parameters not identified (kept at nominal; moved with the others).
        information: ``M`` (r, r) [1 / parameter unit^2].
        covariance: ``P = M^-1`` (r, r); infinite diagonal where ``M`` is singular.
        std: Predicted standard deviation per combination (r,) [m or rad].
        held_out_rms: Predicted held-out position error ``e_held`` [m].
        held_out: Number of held-out configurations ``H``.
        postures: Number of measured configurations in the design.
        noise_std: ``sigma`` [m]; ``orientation_noise``: ``sigma_R`` [rad] or None.
        log_det: ``log det M`` (natural log; ``-inf`` if singular).
    """

    names: list[str]
    units: list[str]
    columns: np.ndarray
    unidentified: list[str]
    information: np.ndarray
    covariance: np.ndarray
    std: np.ndarray
    held_out_rms: float
    held_out: int
    postures: int
    noise_std: float
    orientation_noise: float | None
    log_det: float

    @property
    def determined(self) -> bool:
        """Whether the design determines every identified combination."""
        return bool(np.isfinite(self.log_det))

    def lines(self) -> list[str]:
        """Console summary: the held-out figure, then each combination's std."""
        noise = f"noise {self.noise_std * 1e3:.4g} mm per axis"
        if self.orientation_noise is not None:
            noise += f", {self.orientation_noise * 1e3:.4g} mrad per orientation axis"
        out = [
            f"predicted held-out position error: {self.held_out_rms * 1e3:.4g} mm RMS over "
            f"{self.held_out} random configurations ({self.postures} measured postures, {noise})",
            f"identified combinations: {len(self.names)}; log det M = {self.log_det:.4g}",
        ]
        for name, unit, s in zip(self.names, self.units, self.std, strict=True):
            shown = {"m": "mm", "rad": "mrad"}.get(unit, f"m{unit}")  # rad/Nm: mrad/Nm
            out.append(f"  {name}: std {s * 1e3:.4g} {shown}")
        if self.unidentified:
            out.append("kept at nominal: " + ", ".join(self.unidentified))
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready figures (SI units; ``inf`` written as ``null``)."""

        def finite(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {
            "held_out_rms_m": finite(self.held_out_rms),
            "held_out_configurations": self.held_out,
            "postures": self.postures,
            "noise_std_m": self.noise_std,
            "orientation_noise_rad": self.orientation_noise,
            "log_det_information": finite(self.log_det),
            "combinations": {n: finite(s) for n, s in zip(self.names, self.std, strict=True)},
            "units": dict(zip(self.names, self.units, strict=True)),
            "unidentified": self.unidentified,
        }


def covariance_of(information: np.ndarray, rcond: float = 1e-6) -> tuple[np.ndarray, float]:
    """``(M^-1, log det M)``; ``(inf on the diagonal, -inf)`` when ``M`` is singular: the
    smallest eigenvalue of ``M`` scaled to a unit diagonal (units apart) below ``rcond^2``, the
    threshold of :func:`structural_columns` on singular values."""
    r = information.shape[0]
    d = np.sqrt(np.diag(information)) if r else np.ones(0)
    singular = bool(r) and (np.any(d <= 0) or not np.all(np.isfinite(d)))
    if r and not singular:
        scaled = information / np.outer(d, d)
        singular = bool(np.linalg.eigvalsh(scaled)[0] <= rcond**2)
    if singular:
        cov = np.full((r, r), np.nan)
        np.fill_diagonal(cov, np.inf)
        return cov, float("-inf")
    sign, value = np.linalg.slogdet(information)
    return np.linalg.inv(information), float(value)


def held_out_error(J_held: np.ndarray, covariance: np.ndarray) -> float:
    """``sqrt(mean_h tr(J_h P J_h^T))`` [m] for ``J_held`` (H, m, r) (inf if ``P`` is)."""
    if not np.all(np.isfinite(covariance)):
        return float("inf")
    traces = np.einsum("hmi,ij,hmj->h", J_held, covariance, J_held)
    return float(np.sqrt(max(float(np.mean(traces)), 0.0)))


def predict_accuracy(
    model: MeasurementJacobian,
    Q: np.ndarray,
    noise_std: float,
    Q_held: np.ndarray,
    columns: np.ndarray | None = None,
    orientation_noise: float | None = None,
    rcond: float = 1e-6,
) -> AccuracyPrediction:
    """The predicted accuracy of measuring ``model`` at configurations ``Q``.

    Args:
        model: :class:`TranslationJacobian` or :class:`GeometricJacobian`.
        Q: The design: full configurations (K, nq) of the static postures, or every measured
            sample of a trajectory.
        noise_std: ``sigma`` per position axis [m].
        Q_held: Held-out configurations (H, nq), e.g.
            :func:`adaptkin.calibration.identifiability.random_configurations`.
        columns: The identified columns; default :func:`fit_representatives` of the stack over
            ``Q`` and ``Q_held`` together (what the configurations' range can identify, named
            as the batch fit would move them).
        orientation_noise: ``sigma_R`` [rad], with orientation rows.
        rcond: Pivot threshold of :func:`fit_representatives`.

    Raises:
        InvalidArgument: Bad noise, empty design.
    """
    Q, Q_held = np.atleast_2d(np.asarray(Q, float)), np.atleast_2d(np.asarray(Q_held, float))
    if Q.shape[0] == 0 or Q_held.shape[0] == 0:
        raise InvalidArgument("Q", "need at least one design and one held-out configuration")
    A = model.jacobians(Q)
    J_held_full = model.position_jacobians(Q_held)
    if columns is None:
        p = A.shape[-1]
        reference = np.vstack([A.reshape(-1, p), J_held_full.reshape(-1, p)])
        columns = fit_representatives(model, reference, rcond, np.vstack([Q, Q_held]))
    columns = np.asarray(columns, dtype=int)
    B = information_blocks(A, columns, noise_std, orientation_noise, model.orientation_rows)
    M = np.einsum("kmi,kmj->ij", B, B)
    cov, log_det = covariance_of(M)
    std = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else np.full(len(columns), np.inf)
    chosen = set(columns.tolist())
    return AccuracyPrediction(
        names=[model.names[c] for c in columns],
        units=[model.units[c] for c in columns],
        columns=columns,
        unidentified=[n for k, n in enumerate(model.names) if k not in chosen],
        information=M,
        covariance=cov,
        std=std,
        held_out_rms=held_out_error(J_held_full[:, :, columns], cov),
        held_out=int(Q_held.shape[0]),
        postures=int(Q.shape[0]),
        noise_std=float(noise_std),
        orientation_noise=orientation_noise,
        log_det=log_det,
    )
