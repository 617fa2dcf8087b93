r"""What the active excitation (:class:`adaptkin.arms.active_excitation.ActiveExcitation`)
predicts its choice from: the information a controller holds and the information a segment's
motion would add, for the translation model and for the full geometric model.

An *information source* has

* ``size``: the dimension ``r`` of the information;
* ``current(controller)``: the information ``S`` (r, r) the controller's estimator holds now,
  and for a model whose information depends on the estimate, the estimate it is taken at;
* ``segment_sum(Q)``: ``sum_k A(q_k)^T A(q_k)`` (r, r) over active configurations ``Q``
  (K, n), ``A`` the rows one sample adds to the information;
* ``weight``: the held-out weight ``M`` (r, r) of the ``heldout`` criterion;
* ``reset()``: forget what it read of a run (a new run starts).

**Translation model** (:class:`TranslationSource`): ``A = Y(q)`` on the position rows (the
model is affine in the parameters, ``Y`` and ``M`` depend on ``q`` only), ``S`` is
``controller.stack.S``.

**Full geometric model** (:class:`GeometricSource`): the estimator re-linearises at its
estimate (:mod:`adaptkin.control.geometric_controller`), so the rows a sample adds and the
held-out error's weight depend on where the estimate is. At a segment's start ``current`` reads
the controller's estimate ``theta_hat`` (``controller.phi_hat``) and information ``S``
(``controller.stack.S``, the sum of the re-linearised ``Y^T Y`` of every kept sample), and
moves the prediction's linearisation there (:meth:`adaptkin.arms.excitation_geometric.
GeometricInformation.relinearize`); then

.. math::  A(q; \hat\theta) = W\, \frac{\partial (x, \varphi_R)}{\partial \theta}
           \Big|_{q, \hat\theta, I}, \qquad
           M(\hat\theta) = \frac{1}{H} \sum_h J_h(\hat\theta)^T J_h(\hat\theta)

with ``W`` the whitening of the estimator's rows (position rows as they are, orientation rows
times ``w_R`` [m/rad]), ``I`` the identified columns (pivoted QR at the nominal model) and
``J_h`` the position rows of ``A`` at ``H`` seeded held-out configurations. ``S`` enters on the
identified columns, ``S_{II}``: the information of the identified combinations (the other
columns are, to first order, combinations of them).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from adaptkin.arms.excitation_geometric import GeometricInformation
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.regressor import KinematicRegressor

__all__ = ["GeometricSource", "InformationSource", "TranslationSource"]


class InformationSource(Protocol):
    """The information the active choice predicts from (module docstring)."""

    @property
    def size(self) -> int:
        """Dimension ``r`` of the information."""

    @property
    def weight(self) -> np.ndarray | None:
        """The held-out weight ``M`` (r, r)."""

    def current(self, controller: Any) -> np.ndarray:
        """The information ``S`` (r, r) the controller holds now."""

    def segment_sum(self, Q: np.ndarray) -> np.ndarray:
        """``sum_k A(q_k)^T A(q_k)`` (r, r) at active configurations ``Q`` (K, n)."""

    def reset(self) -> None:
        """Forget what was read of a run."""


def _information(controller: Any, size: int) -> np.ndarray:
    """``controller.stack.S`` as a checked (size, size) float array."""
    S = np.array(getattr(getattr(controller, "stack", None), "S", None), dtype=np.float64)
    if S.shape != (size, size) or not np.all(np.isfinite(S)):
        raise InvalidArgument(
            "controller", f"its information stack.S must be finite ({size}, {size}), got {S.shape}"
        )
    return S


class TranslationSource:
    """The translation model's information: ``A = Y(q)`` on the position rows (module docstring).

    Args:
        regressor: Regressor of the nominal model, the estimated parameters and the task.
        weight: ``M`` (p, p) of the ``heldout`` criterion (None for ``lambda_min``).
    """

    def __init__(self, regressor: KinematicRegressor, weight: np.ndarray | None) -> None:
        self.regressor = regressor
        self._weight = weight
        self.size = len(regressor.parameters)

    @property
    def weight(self) -> np.ndarray | None:
        """``M`` (p, p), fixed: the translation model's ``Y`` does not depend on the estimate."""
        return self._weight

    def reset(self) -> None:
        """Nothing to forget: the translation model's information needs no estimate."""

    def current(self, controller: Any) -> np.ndarray:
        """``controller.stack.S`` (p, p) (a copy)."""
        return np.array(controller.stack.S, dtype=np.float64)

    def segment_sum(self, Q: np.ndarray) -> np.ndarray:
        """``sum_k Y(q_k)^T Y(q_k)`` (p, p), position rows."""
        task, rows = self.regressor.task, self.regressor.task.position_rows
        Y = [self.regressor.evaluate(task.configuration(q)).Y[rows] for q in Q]
        return sum(y.T @ y for y in Y)  # type: ignore[return-value]


class GeometricSource:
    """The full model's information, re-linearised at the controller's estimate (module
    docstring).

    Args:
        information: The whitened Jacobians of the model the controller estimates (its
            ``geometry`` the controller's, its identified columns ``I``); moved to each
            estimate it is read at.
        tolerance: Re-linearise when the estimate moved more than this [m or rad] from the
            prediction's linearisation point.

    Attributes:
        estimates: The estimates ``theta_hat`` (p,) read at each :meth:`current` call since
            the last :meth:`reset`.
    """

    def __init__(self, information: GeometricInformation, tolerance: float = 1e-9) -> None:
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise InvalidArgument("tolerance", f"must be finite and >= 0, got {tolerance}")
        self.information = information
        self.tolerance = float(tolerance)
        self.columns = np.asarray(information.columns)
        self.size = len(self.columns)
        self.estimates: list[np.ndarray] = []

    @property
    def weight(self) -> np.ndarray:
        """``M(theta)`` (r, r) at the current linearisation point."""
        return self.information.weight

    def reset(self) -> None:
        """Forget the estimates read (the linearisation moves at the next :meth:`current`)."""
        self.estimates = []

    def current(self, controller: Any) -> np.ndarray:
        """``S_{II}`` (r, r) of the controller, after moving the prediction to its estimate.

        Raises:
            InvalidArgument: The controller's estimate or information is not of this model's
                size or not finite.
        """
        p = self.information.geometry.size
        theta = np.array(getattr(controller, "phi_hat", None), dtype=np.float64)
        if theta.shape != (p,) or not np.all(np.isfinite(theta)):
            raise InvalidArgument(
                "controller", f"its estimate phi_hat must be {p} finite values, got {theta.shape}"
            )
        S = _information(controller, p)
        if np.max(np.abs(theta - self.information.theta), initial=0.0) > self.tolerance:
            self.information.relinearize(theta)
        self.estimates.append(theta)
        return S[np.ix_(self.columns, self.columns)]

    def segment_sum(self, Q: np.ndarray) -> np.ndarray:
        """``sum_k A(q_k; theta)^T A(q_k; theta)`` (r, r) at the current linearisation."""
        A = self.information.jacobians(Q)
        return np.einsum("kmi,kmj->ij", A, A)
