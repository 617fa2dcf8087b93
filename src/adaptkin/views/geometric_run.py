r"""A full-model run as the record the views draw: a :class:`~adaptkin.sim.run_result.RunResult`.

The scenes (:mod:`adaptkin.views.run_animation`) and the figures (:mod:`adaptkin.views.plots`)
read a :class:`RunResult`; :func:`geometric_run_result` fills one from a
:class:`~adaptkin.sim.geometric_experiment.GeometricRun` and its experiment, in the same
convention as the translation model's record:

- ``x``: the measured marker ``(K, m)`` on the task's axes [m], and on orientation axes the
  rotation vector ``log3(R)`` of the measured orientation [rad] (measurement frame);
- ``x_desired``: the desired point, the excitation ``q_exc(t)`` through the model at
  :attr:`~adaptkin.sim.geometric_experiment.GeometricExperiment.planned_theta` (the initial
  estimate, as the experiment computes it), and ``log3(R_d)`` on orientation axes;
- ``e``: the controller's tracking error (4), ``x_d - x_hat`` on position axes (``x_hat`` the
  estimated model's point at the measured configuration) and ``log3(R_d R_hat^T)`` on
  orientation axes [m, rad];
- ``phi_hat``, ``phi_true``, ``phi_initial``, ``param_names``: ``theta_hat(t)``,
  ``theta_true``, the initial estimate and the names of the full model's vector, in [m] *and*
  [rad] (:meth:`~adaptkin.model.geometric_model.GeometricModel.units`);
- ``lambda_min``: not recorded by the full-model run, NaN.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.sim.run_result import RunResult

__all__ = ["geometric_run_result"]


def geometric_run_result(experiment: Any, run: Any) -> RunResult:
    """The record of a full-model run in :class:`RunResult`'s fields (module docstring).

    Args:
        experiment: The :class:`~adaptkin.sim.geometric_experiment.GeometricExperiment` that ran.
        run: Its :class:`~adaptkin.sim.geometric_experiment.GeometricRun`.

    Returns:
        A :class:`RunResult` (``information="sum"``: the full-model controller's estimator).
    """
    task, geometry = experiment.task, experiment.geometry
    rows = list(task.rows)
    K = len(run.t)
    q_exc = np.array([task.configuration(experiment.excitation.joint_sample(float(t))[0])
                      for t in run.t])  # fmt: skip
    x_d, R_d, _ = geometry.linearize(experiment.planned_theta).evaluate_many(q_exc)
    x = np.empty((K, len(rows)))
    x_desired = np.empty((K, len(rows)))
    for column, row in enumerate(rows):
        if row < 3:
            x[:, column], x_desired[:, column] = run.x[:, row], x_d[:, row]
    if task.has_orientation:
        log_R = np.array([pin.log3(R) for R in run.R])
        log_R_d = np.array([pin.log3(R) for R in R_d])
        for column, row in enumerate(rows):
            if row >= 3:
                x[:, column], x_desired[:, column] = log_R[:, row - 3], log_R_d[:, row - 3]
    initial = experiment.planned_theta
    return RunResult(
        t=run.t,
        x=x,
        x_desired=x_desired,
        e=run.e,
        tau=run.tau,
        q=run.q,
        phi_hat=run.theta,
        phi_true=run.theta_true,
        phi_initial=initial,
        param_names=list(run.names),
        lambda_min=np.full(K, np.nan),
        sigma_min=run.sigma_min,
        axes=list(task.axes),
        joints=list(task.joints),
        frame=task.frame,
        information="sum",
    )
