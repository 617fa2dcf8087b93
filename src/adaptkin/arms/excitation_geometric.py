r"""The full geometric model's information along a joint motion, for the designed excitation
(:func:`adaptkin.arms.excitation_design.design_excitation` with ``source=``).

The full model (:class:`~adaptkin.model.geometric_model.GeometricModel`) is linearised at the
nominal URDF (``theta = 0``, the point the online estimator starts from); its measurement
Jacobian ``A(q) = d(x, phi_R) / d theta`` (rows: the task's positions, then orientations with a
pose task) on the *identified* columns ``I`` (pivoted QR of the stacked Jacobian over seeded
random configurations, :func:`adaptkin.calibration.information.structural_columns`) is whitened
as the estimator weighs the rows: position rows as they are, orientation rows times
``orientation_weight`` [m/rad] (the noise ratio ``sigma / sigma_R``,
:class:`~adaptkin.sim.geometric_experiment.GeometricExperiment`). Then

.. math::  F = \frac{1}{K} \sum_k A_{w}(q_k)^T A_{w}(q_k)

is the information of the run's samples up to ``sigma^2``, and the held-out weight
``M = mean_h J_h^T J_h`` (position rows on ``I``, configurations uniform within the joint limits,
not the validation's) makes ``sigma^2 tr(M F^{-1}) / N`` the first-order predicted mean squared
held-out position error, the ``heldout`` criterion. ``dA/dq`` is by forward differences (the
compiled batch evaluation of the linearisation, one pass per joint).

:meth:`GeometricInformation.relinearize` moves the linearisation to another ``theta`` (the
active excitation's current estimate, :mod:`adaptkin.arms.active_information`): ``A`` and ``M``
are then those at ``theta``, on the same identified columns.
"""

from __future__ import annotations

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.information import structural_columns
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.task import Task

__all__ = ["GeometricInformation"]


class GeometricInformation:
    """Whitened full-model Jacobians and their joint derivatives (module docstring).

    Args:
        geometry: The model and its selected parameters.
        task: The task (its position and orientation rows are measured).
        orientation_weight: ``sigma / sigma_R`` [m/rad] of the orientation rows.
        samples: Random configurations for the identified columns and the held-out weight.
        seed: Their seed (offset by 7919, as :func:`adaptkin.arms.excitation_information.
            held_out_weight`).
        step: Finite-difference step [rad].
    """

    def __init__(
        self,
        geometry: GeometricModel,
        task: Task,
        orientation_weight: float = 0.1,
        samples: int = 200,
        seed: int = 0,
        step: float = 1e-6,
    ) -> None:
        self.task = task
        self.step = float(step)
        self.geometry = geometry
        self.linearization = geometry.linearize(np.zeros(geometry.size))
        rows = list(task.rows)  # 0-2 positions, 3-5 orientations
        self.rows = [r for r in rows if r < 3] + [r for r in rows if r >= 3]
        self.scale = np.array([1.0 if r < 3 else orientation_weight for r in self.rows])
        self._held_out = random_configurations(geometry.robot, task, samples, seed + 7919)
        A = self._jacobians(self._held_out, all_columns=True)
        self.columns = structural_columns(A)
        #: The held-out weight ``M`` (r, r) on the identified columns.
        self.weight = self._weight(A)
        #: What the design depends on (for caching designs).
        self.key = (tuple(geometry.names), float(orientation_weight), int(samples), int(seed))

    def _weight(self, A: np.ndarray) -> np.ndarray:
        """``M = mean_h J_h^T J_h`` from the held-out configurations' ``A`` on all columns."""
        J = A[:, : sum(r < 3 for r in self.rows)][:, :, self.columns]
        return np.einsum("kmi,kmj->ij", J, J) / len(J)

    @property
    def theta(self) -> np.ndarray:
        """The linearisation point (p,) of ``A`` and ``M`` (a copy; zero until
        :meth:`relinearize`)."""
        return self.linearization.theta.copy()

    def relinearize(self, theta: np.ndarray) -> None:
        """Take ``A`` and the held-out weight ``M`` at ``theta`` (p,) (module docstring); the
        identified columns stay."""
        self.linearization = self.geometry.linearize(theta)
        self.weight = self._weight(self._jacobians(self._held_out, all_columns=True))

    def jacobians(self, Q_active: np.ndarray) -> np.ndarray:
        """The whitened ``A`` (K, m, r) at active configurations (K, n)."""
        full = np.array([self.task.configuration(q) for q in np.asarray(Q_active, float)])
        return self._jacobians(full)

    def _jacobians(self, Q: np.ndarray, all_columns: bool = False) -> np.ndarray:
        _, _, Y = self.linearization.evaluate_many(np.asarray(Q, dtype=float))
        A = Y[:, self.rows] * self.scale[None, :, None]
        return A if all_columns else A[:, :, self.columns]

    def __call__(self, Q_active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A (K, m, r), dA/dq (K, m, r, n))`` at active configurations (K, n)."""
        Q_active = np.asarray(Q_active, dtype=float)
        K, n = Q_active.shape
        full = np.array([self.task.configuration(q) for q in Q_active])
        A = self._jacobians(full)
        dA = np.empty((*A.shape, n))
        v = list(self.task.q_indices)
        for j in range(n):
            shifted = full.copy()
            shifted[:, v[j]] += self.step
            dA[..., j] = (self._jacobians(shifted) - A) / self.step
        return A, dA
