r"""Update law (11) and the projection as plain functions of arrays: their definitions.

The estimator (:mod:`adaptkin.estimation.estimator`) runs these equations compiled
(:mod:`adaptkin._kernels.update`, :mod:`adaptkin._kernels.estimator`); the functions here are
the same equations in numpy, and a test holds the kernels to them:

* :func:`update_law_step`: one implicit step of update law (11),
  ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``;
* :class:`ImplicitUpdate`: the same step with its operator cached between changes of ``S``
  (the kernel the estimator calls);
* :func:`project`: the projection onto the bounds (footnote 3).
"""

from __future__ import annotations

import numpy as np

from adaptkin._kernels.update import implicit_update


def update_law_step(
    phi_hat: np.ndarray,
    h: float,
    gamma: np.ndarray,
    W: np.ndarray,
    e: np.ndarray,
    learning_gain: float,
    S: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """One implicit step of update law (11) over ``h`` [s] (before projection).

    ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``.
    """
    p = phi_hat.size
    lhs = np.eye(p) + (h * learning_gain) * (gamma[:, None] * S)
    rhs = phi_hat + h * (-(gamma * (W.T @ e)) + learning_gain * gamma * b)
    return np.linalg.solve(lhs, rhs)


class ImplicitUpdate:
    r"""Update law (11) stepped implicitly, as :func:`update_law_step`, with its operator cached.

    .. math::  \hat\phi^+ = A \hat\phi + c - G\, W^T e, \qquad
        A = (I + h k_{cl} \Gamma S)^{-1},\; c = h k_{cl} A \Gamma b,\; G = h A \Gamma .

    The cache key is the information's ``version`` (incremented whenever ``S`` or ``b`` change)
    and the step ``h`` (within 1e-9 relative: sample times such as ``k * dt`` jitter in their
    last bits). A step with a new key solves the system directly; the second step with the same
    key builds the operator, and later ones apply it (three small products). So a history stack
    (``S`` constant for many steps) pays one factorisation per change, and an information sum
    fed every sample one solve per step. The step runs compiled
    (:func:`adaptkin._kernels.update.implicit_update`), the kernel of the estimator's step.

    Args:
        gamma: Adaptation gains (p,).
        learning_gain: ``k_cl``.
    """

    def __init__(self, gamma: np.ndarray, learning_gain: float) -> None:
        self.gamma = np.ascontiguousarray(gamma, dtype=float)
        self.learning_gain = float(learning_gain)
        p = self.gamma.size
        self._A, self._c, self._G = np.eye(p), np.zeros(p), np.zeros((p, p))
        self._uf, self._ui = np.zeros(1), np.array([-1, 0], dtype=np.int64)
        self._lhs, self._spd, self._lu = np.zeros((p, p)), np.zeros((p, p)), np.zeros((p, p))
        self._pivots = np.zeros(p, dtype=np.int64)
        self._column, self._wte, self._rhs = np.zeros(p), np.zeros(p), np.zeros(p)

    def step(
        self,
        phi_hat: np.ndarray,
        h: float,
        W: np.ndarray,
        e: np.ndarray,
        S: np.ndarray,
        b: np.ndarray,
        version: int,
    ) -> np.ndarray:
        """``phihat+`` (before projection) for the step ``h`` [s] from ``phi_hat``, with ``S``
        and ``b`` at ``version``."""
        out = np.empty_like(self.gamma)
        implicit_update(
            self._A, self._c, self._G, self._uf, self._ui, self.gamma, self.learning_gain,
            np.ascontiguousarray(phi_hat, dtype=float), float(h),
            np.ascontiguousarray(W, dtype=float), np.ascontiguousarray(e, dtype=float),
            np.ascontiguousarray(S, dtype=float), np.ascontiguousarray(b, dtype=float),
            int(version), self._lhs, self._spd, self._lu, self._pivots, self._column, self._wte,
            self._rhs, out,
        )  # fmt: skip
        return out


def project(phi: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The projection of footnote 3 onto the box ``[lower, upper]``, applied after each step of
    update law (11): ``min(max(phi, lower), upper)`` per parameter."""
    return np.minimum(np.maximum(phi, lower), upper)
