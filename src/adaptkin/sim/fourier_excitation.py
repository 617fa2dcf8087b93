r"""A finite Fourier series per joint, mapped through the nominal model (Swevers et al. 1997).

For each active joint ``j`` and harmonic ``l = 1..L`` of the base frequency ``f`` [Hz]
(``w_l = 2 pi f l`` [rad/s]):

.. math::

    q_j(t) &= q_{0,j} + \sum_l \frac{a_{jl}}{w_l} \sin(w_l t)
              - \frac{b_{jl}}{w_l} (\cos(w_l t) - 1) \\
    \dot q_j(t) &= \sum_l a_{jl} \cos(w_l t) + b_{jl} \sin(w_l t) \\
    \ddot q_j(t) &= \sum_l - a_{jl} w_l \sin(w_l t) + b_{jl} w_l \cos(w_l t)

so that ``q(0) = q0``; the design (:mod:`adaptkin.arms.excitation_design`) also asks
``qdot(0) = sum_l a_jl = 0``, a start at rest. The trajectory is periodic, of period ``1 / f``.
All three are linear in the coefficients ``c = (a, b)``: :func:`fourier_basis` gives the maps.
As :class:`~adaptkin.sim.trajectories.JointExcitation`, the desired task trajectory is
``x_d = f_nominal(q(t))``, ``xd_dot = J_nominal(q) qdot`` (reachable by construction), and
``joint_sample`` is the joint reference of a redundant task's null space.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.sim.trajectories import NominalJointTrajectory

__all__ = ["FourierExcitation", "fourier_basis"]


def fourier_basis(
    times: np.ndarray, frequency: float, harmonics: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Maps from one joint's coefficients ``(a_1..a_L, b_1..b_L)`` to its motion.

    Args:
        times: Times (K,) [s].
        frequency: Base frequency ``f`` [Hz].
        harmonics: ``L``.

    Returns:
        ``(P, V, A)``, each (K, 2L): ``q_j(t_k) - q0_j = P[k] @ c_j`` [rad],
        ``qdot_j(t_k) = V[k] @ c_j`` [rad/s], ``qddot_j(t_k) = A[k] @ c_j`` [rad/s^2].
    """
    w = 2.0 * np.pi * frequency * np.arange(1, harmonics + 1)  # (L,) [rad/s]
    arg = np.asarray(times, dtype=float)[:, None] * w
    s, c = np.sin(arg), np.cos(arg)
    P = np.hstack([s / w, (1.0 - c) / w])
    V = np.hstack([c, s])
    A = np.hstack([-s * w, c * w])
    return P, V, A


@dataclass
class FourierExcitation(NominalJointTrajectory):
    """Joint Fourier series around ``q0``, mapped through the nominal model (module docstring).

    Args:
        regressor: Regressor of the nominal model and task (gives ``f`` and ``J``).
        q0: Active joints' start (n,) [rad].
        a, b: Coefficients (n, L) [rad/s].
        frequency: Base frequency ``f`` [Hz].
    """

    regressor: KinematicRegressor
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    frequency: float
    _cache: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.regressor.task.n_joints
        self.q0 = np.asarray(self.q0, dtype=float)
        self.a, self.b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        if self.q0.shape != (n,):
            raise InvalidArgument("q0", f"expected {n} active-joint values, got {self.q0.shape}")
        if self.a.ndim != 2 or self.a.shape[0] != n or self.a.shape != self.b.shape:
            raise InvalidArgument(
                "a, b", f"expected two ({n}, L) arrays, got {self.a.shape} and {self.b.shape}"
            )
        if not (np.isfinite(self.frequency) and self.frequency > 0):
            raise InvalidArgument("frequency", f"must be > 0 Hz, got {self.frequency}")
        self._w = 2.0 * np.pi * self.frequency * np.arange(1, self.a.shape[1] + 1)

    @property
    def harmonics(self) -> int:
        """Number of harmonics ``L``."""
        return int(self.a.shape[1])

    @property
    def period(self) -> float:
        """Period ``1 / f`` [s]."""
        return 1.0 / self.frequency

    def joint_motion(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q(t)`` [rad], ``qdot(t)`` [rad/s], ``qddot(t)`` [rad/s^2], each (n,)."""
        w, a, b = self._w, self.a, self.b
        s, c = np.sin(w * t), np.cos(w * t)
        q = self.q0 + (a * s / w + b * (1.0 - c) / w).sum(axis=1)
        qdot = (a * c + b * s).sum(axis=1)
        qddot = (w * (b * c - a * s)).sum(axis=1)
        return q, qdot, qddot

    def joint_sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``q(t)`` (n,) [rad] and ``qdot(t)`` (n,) [rad/s]."""
        q, qdot, _ = self.joint_motion(t)
        return q, qdot
