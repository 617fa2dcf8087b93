r"""Held-out scoring of a translation-model estimate against the true arm of a simulation.

The model is linear in the estimate, ``x_model(q) = Y(q) beta + c(q)``
(:mod:`adaptkin.model.regressor`), so the held-out position RMS of any ``beta`` [m], or of a whole
history of estimates ``phihat(t)``, is exact and cheap once ``Y`` and ``c`` are evaluated at the
held-out configurations:

.. math::

    \mathrm{RMS}(\beta) = \sqrt{\tfrac{1}{K} \sum_k \| Y(q_k) \beta + c(q_k) - x_{true}(q_k) \|^2}

on the task's position axes. The configurations are seeded uniform draws of the active joints
(:func:`adaptkin.calibration.identifiability.random_configurations`, seed offset by
:data:`adaptkin.calibration.validation.HELD_OUT_SEED`, so not those of the run).
:func:`time_within` reads the time after which such an RMS history stays below a level. Used by
the accuracy study (``adaptkin accuracy``) and the Monte Carlo studies (:mod:`adaptkin.studies`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.arms.setup import ArmSetup
from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.validation import HELD_OUT_SEED
from adaptkin.model.regressor import KinematicRegressor

__all__ = ["HeldOut", "held_out", "time_within"]


@dataclass(frozen=True)
class HeldOut:
    """Held-out configurations with what is needed to score any estimate.

    Attributes:
        Y: Position rows of the regressor at each configuration (K, 3, p).
        c: Position rows of ``c(q)`` (K, 3) [m].
        x_true: True frame positions (K, 3) [m].
    """

    Y: np.ndarray
    c: np.ndarray
    x_true: np.ndarray

    def rms(self, beta: np.ndarray) -> np.ndarray:
        """Held-out position RMS [m] of the estimate(s) ``beta`` (p,) or (T, p)."""
        beta = np.asarray(beta, dtype=float)
        predicted = np.einsum("kmp,...p->...km", self.Y, beta) + self.c
        return np.sqrt(((predicted - self.x_true) ** 2).sum(axis=-1).mean(axis=-1))


def held_out(setup: ArmSetup, samples: int = 200, seed: int = 0) -> HeldOut:
    """Seeded held-out configurations of the active joints of an arm setup
    (:class:`~adaptkin.arms.setup.ArmSetup`)."""
    task = setup.task
    regressor = KinematicRegressor(setup.nominal, setup.parameters, task)
    true_model = setup.true_robot.model
    true_data = true_model.createData()
    frame = setup.true_robot.frame_id(task.frame)
    rows = [k for k, r in enumerate(task.rows) if r < 3]
    axes = [task.rows[k] for k in rows]
    Y, c, x_true = [], [], []
    for q in random_configurations(setup.nominal, task, samples, seed + HELD_OUT_SEED):
        kin = regressor.evaluate(q)
        Y.append(kin.Y[rows])
        c.append(kin.c[rows])
        pin.forwardKinematics(true_model, true_data, q)
        x_true.append(pin.updateFramePlacement(true_model, true_data, frame).translation[axes])
    return HeldOut(np.array(Y), np.array(c), np.array(x_true))


def time_within(t: np.ndarray, rms: np.ndarray, level: float) -> float:
    """First time [s] after which ``rms`` stays at or below ``level`` (NaN if it never does)."""
    above = np.flatnonzero(rms > level)
    if above.size == 0:
        return float(t[0])
    if above[-1] == rms.size - 1:
        return float("nan")
    return float(t[above[-1] + 1])
