r"""The information of an excitation and its gradient: the criteria of the designed and active
excitations (:mod:`adaptkin.arms.excitation_design`, :mod:`adaptkin.arms.active_excitation`).

Over ``K`` active configurations ``q_k``, ``F = (1/K) sum_k Y(q_k)^T Y(q_k)`` on the position rows
of the regressor of the estimated parameters. Criteria (:data:`CRITERIA`): ``-log tr(M F^-1)``
(I-optimality, ``M`` from :func:`held_out_weight`: the predicted held-out error), ``log det F``
(D-optimality) and ``lambda_min(F)`` (E-optimality). Gradients with respect to the ``q_k`` are
exact, from ``dY/dq_j = B[:, :, j]`` (:class:`adaptkin.model.regressor.Kinematics`);
:func:`manipulability_margin` gives ``lambda_min(J J^T)`` of the nominal task Jacobian, the
singularity margin, and its gradient by forward differences.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = [
    "CRITERIA",
    "held_out_weight",
    "information_criterion",
    "information_value",
    "manipulability_margin",
    "regressors_at",
]

#: Criteria of :func:`adaptkin.arms.excitation_design.design_excitation`.
CRITERIA = ("heldout", "logdet", "lambda_min")


def information_value(
    Y: np.ndarray, B: np.ndarray, criterion: str, M: np.ndarray | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """Criterion of ``F = mean_k Y_k^T Y_k`` from ``Y`` (K, mp, p) and ``B = dY/dq``
    (K, mp, p, n): ``(value, gradient (K, n), F)``; ``M`` for ``heldout``."""
    K = Y.shape[0]
    F = np.einsum("kra,krb->ab", Y, Y) / K
    eigenvalues, vectors = np.linalg.eigh(F)
    if eigenvalues[0] <= 1e-10 * max(eigenvalues[-1], 1e-300) and criterion != "lambda_min":
        return -np.inf, np.zeros((K, B.shape[-1])), F  # singular: no estimate
    inverse = (vectors / eigenvalues) @ vectors.T
    if criterion == "heldout":
        if M is None:
            raise InvalidArgument("M", "the heldout criterion needs its weight M")
        trace = float(np.trace(M @ inverse))
        H = inverse @ M @ inverse  # d tr(M F^-1) = -tr(H dF)
        gradient = 2.0 / (K * trace) * np.einsum("krb,krbj->kj", Y @ H, B)
        return -float(np.log(trace)), gradient, F
    if criterion == "logdet":
        G = Y @ inverse  # (K, mp, p)
        return float(np.sum(np.log(eigenvalues))), 2.0 / K * np.einsum("krb,krbj->kj", G, B), F
    if criterion == "lambda_min":
        v = vectors[:, 0]
        return float(eigenvalues[0]), 2.0 / K * np.einsum("kr,krbj,b->kj", Y @ v, B, v), F
    raise InvalidArgument("criterion", f"must be one of {', '.join(CRITERIA)}, got {criterion!r}")


def regressors_at(regressor: KinematicRegressor, Q: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position rows of ``Y`` (K, mp, p), ``B`` (K, mp, p, n) and the nominal task Jacobians
    ``J`` (K, m, n) at active configurations ``Q`` (K, n)."""
    task = regressor.task
    rows = task.position_rows
    kins = [regressor.evaluate(task.configuration(q)) for q in Q]
    return (
        np.array([k.Y[rows] for k in kins]),
        np.array([k.B[rows] for k in kins]),
        np.array([k.J_nominal for k in kins]),
    )


def information_criterion(
    regressor: KinematicRegressor,
    Q: np.ndarray,
    criterion: str = "logdet",
    M: np.ndarray | None = None,
) -> tuple[float, np.ndarray, np.ndarray]:
    """Criterion of the information ``F`` at active configurations ``Q`` (K, n) and its
    gradient with respect to them (module docstring).

    Returns:
        ``(value, gradient (K, n), F (p, p))``; ``value`` is ``log det F``,
        ``lambda_min(F)`` or ``-log tr(M F^-1)`` (``-inf`` for a singular ``F``).
    """
    Y, B, _ = regressors_at(regressor, np.asarray(Q, dtype=float))
    return information_value(Y, B, criterion, M)


def held_out_weight(
    robot: Robot, parameters: ParameterSet, task: Task, samples: int = 200, seed: int = 0
) -> np.ndarray:
    """``M = mean_j Y(q_j)^T Y(q_j)`` (p, p) over seeded uniform configurations of the active
    joints within their limits (:func:`adaptkin.calibration.identifiability.
    random_configurations`, seed ``seed + 7919``: not the validation's): the ``heldout``
    criterion's weight, so that ``sigma^2 tr(M F^-1) / N`` is the predicted mean squared
    held-out position error of the least-squares estimate from ``N`` samples."""
    regressor = KinematicRegressor(robot, parameters, task)
    rows = task.position_rows
    Y = np.array([
        regressor.evaluate(q).Y[rows]
        for q in random_configurations(robot, task, samples, seed + 7919)
    ])  # fmt: skip
    return np.einsum("kra,krb->ab", Y, Y) / samples


def manipulability_margin(
    regressor: KinematicRegressor, Q: np.ndarray, step: float = 1e-6, gradient: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """``lambda_min(J J^T)`` (K,) [m^2/rad^2] of the nominal task Jacobian at ``Q`` (K, n),
    and its gradient (K, n) (``v^T d(J J^T) v``, ``dJ/dq`` by forward differences of
    ``step`` [rad]; zeros without ``gradient``, which spares the ``n`` evaluations per
    configuration)."""
    Q = np.asarray(Q, dtype=float)
    _, _, J = regressors_at(regressor, Q)
    K, n = Q.shape
    values, derivative = np.empty(K), np.zeros((K, n))
    task = regressor.task
    for k in range(K):
        eigenvalues, vectors = np.linalg.eigh(J[k] @ J[k].T)
        values[k], v = eigenvalues[0], vectors[:, 0]
        Jv = J[k].T @ v
        for j in range(n if gradient else 0):
            q = Q[k].copy()
            q[j] += step
            dJ = (regressor.evaluate(task.configuration(q)).J_nominal - J[k]) / step
            derivative[k, j] = 2.0 * (v @ dJ) @ Jv
    return values, derivative
