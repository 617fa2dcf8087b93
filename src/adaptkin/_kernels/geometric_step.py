r"""The full-model controller's step, compiled: :func:`geometric_step`, and the information of a
batch of points at a linearisation, :func:`accumulate_points`.

The equations are those of :mod:`adaptkin.control.geometric_controller` and
:mod:`adaptkin.model.geometric_model`; the state is
:class:`adaptkin._kernels.geometric_state.GeometricArrays`. In order, per sample:

1. the model at ``theta_L``: ``x``, ``R``, ``Y``, ``J`` (:func:`measurement_eval`, on the
   Pinocchio pass at the deflected configuration when the model has gravity compliances; their
   columns then scaled by the joints' gravity torques, :func:`_scale_columns`);
2. measured samples: ``x_net = r + Y theta_L`` on the task rows (position residual [m],
   weighted orientation residual ``w_R log3(R_measured R^T)``) and the estimator's step
   (:func:`adaptkin._kernels.estimator.estimator_record`, ``estimator_update``);
3. the tracking error (4) and control law (6) on the measured point's Jacobian, damped
   (:func:`adaptkin._kernels.control.damped_command`); on a redundant task (more joints than
   task rows) the damped pseudo-inverse plus the null-space part of ``s.scratch_null``,
   ``tau = z + J^+ (xd_dot + K_e e - J z)``
   (:func:`adaptkin._kernels.control.redundant_command`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .control import damped_command, redundant_command
from .estimator import NEED_GROW as ESTIMATOR_NEED_GROW
from .estimator import estimator_record, estimator_update
from .geometry import measurement_eval
from .information import gram_products
from .linalg import rotation_error
from .step import is_rotation

#: :func:`geometric_step` results.
OK, NEED_GROW = 0, 8
#: :func:`geometric_inputs` results: all finite; finite but ``x`` is not (a missing
#: measurement); something else is not finite, or a rotation is not one.
INPUTS_OK, INPUTS_MISSING, INPUTS_BAD = 0, 1, -1


@njit(cache=True)
def _finite(a) -> bool:  # type: ignore[no-untyped-def]
    for value in a.flat:
        if not math.isfinite(value):
            return False
    return True


@njit(cache=True)
def geometric_inputs(q, x, xd, xd_dot, R, R_d, orientation) -> int:  # type: ignore[no-untyped-def]
    """The value checks of one step's inputs (their shapes checked before), in one call:
    ``q``, ``xd``, ``xd_dot``, ``R``, ``R_d`` finite, and with ``orientation`` both rotations
    proper orthonormal (:func:`adaptkin._kernels.step.is_rotation`). Returns
    :data:`INPUTS_OK`, :data:`INPUTS_MISSING` (``x`` not finite) or :data:`INPUTS_BAD` (the
    caller words the error)."""
    if not (_finite(q) and _finite(xd) and _finite(xd_dot) and _finite(R) and _finite(R_d)):
        return INPUTS_BAD
    if orientation and not (is_rotation(R) and is_rotation(R_d)):
        return INPUTS_BAD
    return INPUTS_OK if _finite(x) else INPUTS_MISSING


@njit(cache=True)
def _scale_columns(Y6, columns, values) -> None:  # type: ignore[no-untyped-def]
    """``Y6[:, columns[k]] *= values[k]``: a compliance's column is its joint's offset-like
    column times the joint's gravity torque [Nm]."""
    for k in range(columns.shape[0]):
        c, v = columns[k], values[k]
        for a in range(Y6.shape[0]):
            Y6[a, c] *= v


@njit(cache=True)
def _task_rows(s, x_meas, R_meas, Y, x_net) -> None:  # type: ignore[no-untyped-def]
    """``Y`` (m, p) and ``x_net`` (m,) of a measured sample on the task rows (step 2)."""
    rows, w = s.rows, s.config[0].orientation_weight
    p = Y.shape[1]
    rot = s.scratch_rot
    has_rotation = False
    for k in range(rows.shape[0]):
        if rows[k] >= 3:
            has_rotation = True
    if has_rotation:
        rotation_error(R_meas, s.R, s.scratch_R, rot)
    theta, x_model, Y6 = s.lin_theta, s.x, s.Y6
    for k in range(rows.shape[0]):
        row = rows[k]
        scale = 1.0 if row < 3 else w
        residual = x_meas[row] - x_model[row] if row < 3 else w * rot[row - 3]
        value = residual
        for c in range(p):
            Y[k, c] = scale * Y6[row, c]
            value += Y[k, c] * theta[c]
        x_net[k] = value


@njit(cache=True)
def geometric_step(s, t, J6, K, H, x_meas, R_meas, measured, xd, xd_dot, R_d) -> int:  # type: ignore[no-untyped-def]  # noqa: E501
    """One step (module docstring); ``tau`` into ``s.tau``, the error into ``s.error``.
    Returns :data:`OK`, or :data:`NEED_GROW` (the window ring is full; nothing but outputs
    changed: grow it and call again)."""
    measurement_eval(
        J6, K, H, s.A_host, s.A_block, s.C, s.base_R, s.base_t, s.marker, s.marker_columns,
        s.base_t_columns, s.base_w_columns, s.Jr_base, s.x, s.R, s.Y6, s.Jq, s.scratch_xi,
    )  # fmt: skip
    _scale_columns(s.Y6, s.scale_columns, s.scale_values)
    rows, est = s.rows, s.estimator
    m = rows.shape[0]
    point, orientation = s.scratch_point, s.scratch_orientation
    if measured:
        _task_rows(s, x_meas, R_meas, s.Y, s.x_net)
        if estimator_record(est, t, s.x_net, s.Y) == ESTIMATOR_NEED_GROW:
            return NEED_GROW
        estimator_update(est, t)
        for a in range(3):
            point[a] = x_meas[a]
            for b in range(3):
                orientation[a, b] = R_meas[a, b]
    else:  # the estimated model's prediction, to first order about theta_L
        phi, theta, x_model, Y6, R_model = est.phi, s.lin_theta, s.x, s.Y6, s.R
        for a in range(3):
            value = x_model[a]
            for c in range(phi.shape[0]):
                value += Y6[a, c] * (phi[c] - theta[c])
            point[a] = value
            for b in range(3):
                orientation[a, b] = R_model[a, b]
    e, rot = s.error, s.scratch_rot
    has_rotation = False
    for k in range(m):
        if rows[k] >= 3:
            has_rotation = True
    if has_rotation:
        rotation_error(R_d, orientation, s.scratch_R, rot)
    for k in range(m):
        row = rows[k]
        e[k] = xd[k] - point[row] if row < 3 else rot[row - 3]
    vcols, Jt, rhs, ke, Jq = s.vcols, s.Jt, s.scratch_rhs, s.control_gain, s.Jq
    for k in range(m):
        for j in range(vcols.shape[0]):
            Jt[k, j] = Jq[rows[k], vcols[j]]
        rhs[k] = xd_dot[k] + ke[k] * e[k]
    config = s.config[0]
    if vcols.shape[0] == m:
        sigma = damped_command(
            Jt, rhs, config.singular_threshold, config.max_damping, s.scratch_lu,
            s.scratch_pivots, s.scratch_svd, s.scratch_mm, s.scratch_mm2, s.scratch_y, s.tau,
        )  # fmt: skip
    else:  # redundant: damped pseudo-inverse plus the null-space part of s.scratch_null
        sigma = redundant_command(
            Jt, rhs, s.scratch_null, config.singular_threshold, config.max_damping, s.scratch_svd,
            s.scratch_mm, s.scratch_mm2, s.scratch_y, rhs, s.tau,
        )  # fmt: skip
    s.clock[0].sigma_min = sigma
    return OK


@njit(cache=True)
def accumulate_points(s, J6s, Ks, Hs, xs, Rs, S, b, scales) -> None:  # type: ignore[no-untyped-def]
    """Add the information of points ``k`` (their Pinocchio passes ``J6s[k]``, ``Ks[k]``,
    ``Hs[k]`` at ``s.lin_theta``, measurements ``xs[k]``, ``Rs[k]``; ``scales[k]`` the
    gravity torques of ``s.scale_columns``, (K, n_c)) to ``S += Y^T Y``, ``b += Y^T x_net``
    (the rebuild of a re-linearised information)."""
    Y, x_net = s.scratch_Y, s.scratch_x_net
    m, p = Y.shape
    rows = np.arange(m)
    G, g = np.empty((p, p)), np.empty(p)
    for k in range(xs.shape[0]):
        measurement_eval(
            J6s[k], Ks[k], Hs[k], s.A_host, s.A_block, s.C, s.base_R, s.base_t, s.marker,
            s.marker_columns, s.base_t_columns, s.base_w_columns, s.Jr_base, s.x, s.R, s.Y6, s.Jq,
            s.scratch_xi,
        )  # fmt: skip
        _scale_columns(s.Y6, s.scale_columns, scales[k])
        _task_rows(s, xs[k], Rs[k], Y, x_net)
        gram_products(Y, x_net, rows, G, g)  # the sums entry by entry, bit for bit
        for a in range(p):
            b[a] += g[a]
            Sa, Ga = S[a], G[a]
            for c in range(p):
                Sa[c] += Ga[c]
