r"""Desired task trajectories ``x_d(t)`` [m] and ``xd_dot(t)`` [m/s].

A trajectory is any object with ``sample(t) -> (x_d, xd_dot)``; the task vector's order is the
task's axes. Two are provided:

* :class:`PaperCircle`, Sec. V of the paper:
  ``x_d = [0.45 + 0.1 (1 - exp(-0.5 t)) cos(pi t), 0.45 + 0.1 (1 - exp(-0.5 t)) sin(pi t)]``.
* :class:`JointExcitation`, the default for any arm: a smooth multi-sine of the active joints
  around ``q0``, mapped through the *nominal* model, ``x_d(t) = f_nominal(q_exc(t))``, so that it is
  reachable and exciting whatever the arm (docs/arms.md, "Reachable excitation").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.regressor import KinematicRegressor, Kinematics


class Trajectory(Protocol):
    """A desired task trajectory.

    Tasks with orientation axes also need ``rotation(t) -> R_d`` (3, 3), the desired orientation
    in the world; ``sample`` then gives the desired world angular velocity on those rows.
    """

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired position (m,) [m] and velocity (m,) [m/s] at time ``t`` [s]."""
        ...


@dataclass(frozen=True)
class PaperCircle:
    """The paper's desired trajectory (Sec. V), on two task axes.

    Attributes:
        center: Circle centre [m].
        radius: Final radius [m].
        rate: Rate of the radius ramp ``1 - exp(-rate t)`` [1/s].
        omega: Angular frequency [rad/s].
    """

    center: tuple[float, float] = (0.45, 0.45)
    radius: float = 0.1
    rate: float = 0.5
    omega: float = np.pi

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        ramp = 1.0 - np.exp(-self.rate * t)
        ramp_dot = self.rate * np.exp(-self.rate * t)
        c, s = np.cos(self.omega * t), np.sin(self.omega * t)
        r = self.radius
        x = np.array([self.center[0] + r * ramp * c, self.center[1] + r * ramp * s])
        v = np.array(
            [
                r * (ramp_dot * c - ramp * self.omega * s),
                r * (ramp_dot * s + ramp * self.omega * c),
            ]
        )
        return x, v


class NominalJointTrajectory:
    r"""A desired task trajectory made from a joint trajectory through the nominal model:
    ``x_d = f_nominal(q_d(t))``, ``xd_dot = J_nominal(q_d) qdot_d`` and ``R_d = R_nominal(q_d)``.

    Subclasses (dataclasses) give ``regressor`` (the nominal model and task), a ``_cache`` field
    (``None`` at start) and :meth:`joint_sample`; the kinematics at the last ``t`` are kept, so
    that :meth:`sample` and :meth:`rotation` at the same time share one evaluation.
    """

    regressor: KinematicRegressor
    _cache: tuple | None

    def joint_sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``q_d(t)`` (n,) [rad] and ``qdot_d(t)`` (n,) [rad/s]."""
        raise NotImplementedError

    def _kinematics(self, t: float) -> tuple[Kinematics, np.ndarray]:
        if self._cache is None or self._cache[0] != t:
            q_active, qdot = self.joint_sample(t)
            kin = self.regressor.evaluate(self.regressor.task.configuration(q_active))
            self._cache = (t, kin, qdot)
        return self._cache[1], self._cache[2]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``x_d`` (m,) and ``xd_dot`` (m,): on orientation rows, 0 and ``omega_d`` [rad/s].

        ``xd_dot = J_nominal(q_d) qdot_d``; the angular rows of the ``LOCAL_WORLD_ALIGNED``
        Jacobian give the desired world angular velocity. The desired orientation is
        :meth:`rotation`.
        """
        kin, qdot = self._kinematics(t)
        return kin.x_nominal.copy(), kin.J_nominal @ qdot

    def rotation(self, t: float) -> np.ndarray:
        """Desired orientation ``R_d(t)`` (3, 3) of the task frame in the world (nominal model)."""
        kin, _ = self._kinematics(t)
        return kin.pose.rotation.copy()


@dataclass
class JointExcitation(NominalJointTrajectory):
    r"""Joint-space multi-sine mapped through the nominal model.

    ``q_exc(t) = q0 + r(t) sum_k A_jk sin(2 pi f_jk t + p_jk)`` for each active joint ``j``, with
    a ramp ``r(t) = 1 - exp(-t / ramp_time)`` so that ``x_d(0) = f_nominal(q0)``;
    ``x_d = f_nominal(q_exc)`` and ``xd_dot = J_nominal(q_exc) qdot_exc``.

    Args:
        regressor: Regressor of the nominal model and task (gives ``f`` and ``J``).
        q0: Active joints' centre (n,) [rad].
        amplitude: Peak excursion per joint [rad], scalar or (n,).
        frequencies: Base frequencies [Hz]; joint ``j`` uses ``f * (1 + 0.37 j)`` per component.
        ramp_time: Time constant of the amplitude ramp [s].
        seed: Seed of the phases.
        lower, upper: Optional joint limits (n,); the excursion is scaled to stay inside them.
    """

    regressor: KinematicRegressor
    q0: np.ndarray
    amplitude: float | Sequence[float] = 0.4
    frequencies: Sequence[float] = (0.11, 0.23)
    ramp_time: float = 0.5
    seed: int = 0
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    _A: np.ndarray = field(init=False, repr=False)
    _cache: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.regressor.task.n_joints
        self.q0 = np.asarray(self.q0, dtype=float)
        if self.q0.shape != (n,):
            raise InvalidArgument(
                "q0", f"expected {n} active-joint values, got shape {self.q0.shape}"
            )
        amplitude = np.broadcast_to(np.asarray(self.amplitude, dtype=float), (n,)).copy()
        if self.lower is not None and self.upper is not None:
            room = np.minimum(self.q0 - np.asarray(self.lower), np.asarray(self.upper) - self.q0)
            amplitude = np.minimum(amplitude, 0.9 * np.maximum(room, 0.0))
        k = len(self.frequencies)
        rng = np.random.default_rng(self.seed)
        self._freq = np.array(
            [[f * (1.0 + 0.37 * j) for f in self.frequencies] for j in range(n)]
        )  # (n, k) [Hz]
        self._phase = rng.uniform(0, 2 * np.pi, size=(n, k))
        self._A = amplitude[:, None] / k * np.ones((n, k))

    def joint_sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Excitation ``q_exc(t)`` (n,) [rad] and ``qdot_exc(t)`` (n,) [rad/s]."""
        r = 1.0 - np.exp(-t / self.ramp_time)
        r_dot = np.exp(-t / self.ramp_time) / self.ramp_time
        arg = 2 * np.pi * self._freq * t + self._phase
        wave = (self._A * np.sin(arg)).sum(axis=1)
        wave_dot = (self._A * 2 * np.pi * self._freq * np.cos(arg)).sum(axis=1)
        return self.q0 + r * wave, r_dot * wave + r * wave_dot
