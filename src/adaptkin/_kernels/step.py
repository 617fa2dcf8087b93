r"""The controller's step: validation, regressor, the estimator's step, control law (6).

:func:`controller_step` takes the controller's state
(:class:`adaptkin._kernels.state.ControllerState`) and one sample, in order:

1. **Validation**: time increasing, finite ``q``, desired sample; rotations finite, orthonormal
   and proper (:func:`is_rotation`); ``x`` finite or NaN (missing). Nothing changes before
   every check has passed.
2. **Regressor** at ``q`` from one Pinocchio pass: ``x_nominal``, ``Y``, ``c``, ``J``, ``B``
   (:func:`adaptkin._kernels.regressor.regressor_eval`, :mod:`adaptkin.model.regressor`).
3. **Orientation error** ``e_R = log3(R_d R^T)`` on the orientation rows (eq. (4)).
4. **Estimator** (measured samples): the estimator's step
   (:mod:`adaptkin._kernels.estimator`) on ``x_net = x - c`` and ``Y``; then ``e = x_d - x``.
   A missing sample uses the model's prediction, ``e = x_d - (Y phihat + c)``, and does not
   update.
5. **Control law (6)**: ``Jhat = J + sum_k (phihat - phi_0)_k B_k`` (eq. (7)),
   ``tau = Jhat^-1 (xd_dot + K_e e)``, damped near singularities
   (:func:`adaptkin._kernels.control.damped_command`), clipped to the joint-velocity limit. A
   redundant task (more joints than axes) uses the damped pseudo-inverse and adds the
   null-space part of ``scratch_null``,
   ``tau = J^+ (xd_dot + K_e e) + (I - J^+ J) z`` (:func:`~adaptkin._kernels.control.
   redundant_command`).
6. **Tracking term** of the next update: ``W = B tau`` and ``e`` into the estimator's
   ``tracking_W``, ``tracking_e`` (zero after a missing sample).

Each step is a function of its own (:func:`step_validate`, :func:`step_regressor`,
:func:`step_orientation`, :func:`step_predicted_error` or :func:`step_net_measurement` +
:func:`~adaptkin._kernels.estimator.estimator_record` +
:func:`~adaptkin._kernels.estimator.estimator_update` + :func:`step_measured_error`,
:func:`step_command`, :func:`step_tracking_term`), called in that order by the one compiled
:func:`controller_step`; the benchmark times them one by one
(:mod:`adaptkin.apps.bench_parts`).

Status codes: :data:`OK` (measured sample), :data:`OK_MISSING` (no measurement), or an error
(nothing changed): :data:`ERR_TIME`, :data:`ERR_Q`, :data:`ERR_X_INFINITE`, :data:`ERR_XD`,
:data:`ERR_XD_DOT`, :data:`ERR_ROTATION`, and :data:`NEED_GROW` (the window ring is full: grow
it and call again).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types

from .control import damped_command, redundant_command
from .estimator import NEED_GROW as ESTIMATOR_NEED_GROW
from .estimator import estimator_record, estimator_update
from .linalg import rotation_error
from .regressor import regressor_eval

OK, OK_MISSING = 0, 1
ERR_TIME, ERR_Q, ERR_X_INFINITE, ERR_XD, ERR_XD_DOT, ERR_ROTATION, NEED_GROW = 2, 3, 4, 5, 6, 7, 8

#: Largest ``|(R^T R - I)_ij|`` of a rotation given to the step (float32 sensors: ~1e-7).
ROTATION_TOLERANCE = 1e-6


@njit(cache=True)
def _finite(a: np.ndarray) -> bool:
    for k in range(a.shape[0]):
        if not math.isfinite(a[k]):
            return False
    return True


@njit(cache=True)
def is_rotation(R: np.ndarray) -> bool:
    """``R`` (3, 3) finite, orthonormal (``|R^T R - I| <= ROTATION_TOLERANCE`` entrywise) and
    proper (``det R > 0``)."""
    for a in range(3):
        for c in range(3):
            if not math.isfinite(R[a, c]):
                return False
    for a in range(3):
        for c in range(3):
            dot = R[0, a] * R[0, c] + R[1, a] * R[1, c] + R[2, a] * R[2, c]
            if abs(dot - (1.0 if a == c else 0.0)) > ROTATION_TOLERANCE:
                return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return det > 0.0


@njit(cache=True)
def step_validate(s, t, q, x, xd, xd_dot, R, R_d) -> int:  # type: ignore[no-untyped-def]
    """Step 1: :data:`OK`, :data:`OK_MISSING` (``x`` has a NaN) or an error status."""
    clock = s.clock[0]
    if clock.has_t == 1 and not t > clock.last_t:
        return ERR_TIME
    if not _finite(q):
        return ERR_Q
    status = OK
    for r in range(x.shape[0]):
        if math.isinf(x[r]):
            return ERR_X_INFINITE
        if math.isnan(x[r]):
            status = OK_MISSING
    if not _finite(xd):
        return ERR_XD
    if not _finite(xd_dot):
        return ERR_XD_DOT
    if s.orientation_rows.shape[0] > 0 and not (is_rotation(R) and is_rotation(R_d)):
        return ERR_ROTATION
    return status


@njit(cache=True)
def _control_law(s, xd_dot: np.ndarray, e: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """Step 5: ``Jhat`` of eq. (7), ``tau`` of law (6) (damped, clipped) into ``s.tau``; on a
    redundant task, the pseudo-inverse law with the null-space motion ``s.scratch_null``."""
    est = s.estimator
    phi, phi0, J, B, Jhat = est.phi, s.phi0, s.J, s.B, s.Jhat
    m, n = J.shape
    p = phi.shape[0]
    for r in range(m):
        for j in range(n):
            Jhat[r, j] = J[r, j]
    for r in s.position_rows:  # B is zero on the orientation rows
        for j in range(n):
            value = J[r, j]
            for k in range(p):
                value += (phi[k] - phi0[k]) * B[r, k, j]
            Jhat[r, j] = value
    rhs, ke = s.scratch_rhs, s.control_gain
    for r in range(m):
        rhs[r] = xd_dot[r] + ke[r] * e[r]
    config, clock, tau = s.config[0], s.clock[0], s.tau
    if m == n:
        sigma = damped_command(
            Jhat, rhs, config.singular_threshold, config.max_damping, s.scratch_lu,
            s.scratch_pivots, s.scratch_svd, s.scratch_mm, s.scratch_mm2, s.scratch_y, tau,
        )  # fmt: skip
    else:  # redundant task: damped pseudo-inverse plus the null-space motion of scratch_null
        sigma = redundant_command(
            Jhat, rhs, s.scratch_null, config.singular_threshold, config.max_damping,
            s.scratch_svd, s.scratch_mm, s.scratch_mm2, s.scratch_y, rhs, tau,
        )  # fmt: skip
    clock.sigma_min = sigma
    clock.sigma_known = 0 if math.isnan(sigma) else 1
    clock.clipped = 0
    if config.has_velocity_limit == 1:
        vmax = s.max_joint_velocity
        for j in range(n):
            clipped = min(max(tau[j], -vmax[j]), vmax[j])
            if clipped != tau[j]:
                clock.clipped = 1
            tau[j] = clipped


@njit(cache=True)
def step_regressor(s, J6, K, H) -> None:  # type: ignore[no-untyped-def]
    """Step 2: ``x_nominal``, ``Y``, ``c``, ``J``, ``B`` at the configuration of the Pinocchio
    pass ``(J6, K, H)``."""
    regressor_eval(
        J6, K, H, s.kcol, s.u, s.moves, s.task_rows, s.task_vcols, s.phi0, s.x_nominal, s.Y,
        s.c, s.J, s.B,
    )  # fmt: skip


@njit(cache=True)
def step_orientation(s, R, R_d) -> None:  # type: ignore[no-untyped-def]
    """Step 3: ``e_R = log3(R_d R^T)`` [rad] into ``scratch_rot`` (pose tasks only)."""
    if s.orientation_rows.shape[0] > 0:
        rotation_error(R_d, R, s.scratch_R, s.scratch_rot)


@njit(cache=True)
def step_predicted_error(s, xd) -> None:  # type: ignore[no-untyped-def]
    """Step 4, missing sample: ``e = x_d - (Y phihat + c)`` into ``scratch_e``."""
    e, phi, c_vec, Y = s.scratch_e, s.estimator.phi, s.c, s.Y
    m, p = Y.shape
    for r in range(m):
        value = c_vec[r]
        for k in range(p):
            value += Y[r, k] * phi[k]
        e[r] = xd[r] - value
    _orientation_rows(s, e)


@njit(cache=True)
def step_net_measurement(s, x) -> None:  # type: ignore[no-untyped-def]
    """Step 4, measured sample: ``x`` with its orientation rows zeroed into ``scratch_x`` (``Y``
    and ``c`` are zero there: no information on ``phi``), ``x_net = x - c`` into
    ``scratch_x_net``, the estimator's input."""
    xv, x_net, c_vec = s.scratch_x, s.scratch_x_net, s.c
    m = xv.shape[0]
    for r in range(m):
        xv[r] = x[r]
    orientation_rows = s.orientation_rows
    for k in range(orientation_rows.shape[0]):
        xv[orientation_rows[k]] = 0.0
    for r in range(m):
        x_net[r] = xv[r] - c_vec[r]


@njit(cache=True)
def step_measured_error(s, xd) -> None:  # type: ignore[no-untyped-def]
    """Step 4, measured sample, after the estimator: ``e = x_d - x`` into ``scratch_e``."""
    e, xv = s.scratch_e, s.scratch_x
    for r in range(e.shape[0]):
        e[r] = xd[r] - xv[r]
    _orientation_rows(s, e)


@njit(cache=True)
def _orientation_rows(s, e) -> None:  # type: ignore[no-untyped-def]
    rows, axes, rot = s.orientation_rows, s.orientation_axes, s.scratch_rot
    for k in range(rows.shape[0]):
        e[rows[k]] = rot[axes[k]]


@njit(cache=True)
def step_command(s, xd_dot) -> None:  # type: ignore[no-untyped-def]
    """Step 5: law (6) on the error in ``scratch_e``; ``tau`` into ``s.tau``."""
    _control_law(s, xd_dot, s.scratch_e)


@njit(cache=True)
def step_tracking_term(s, t, missing) -> int:  # type: ignore[no-untyped-def]
    """Step 6: ``W = B tau`` and ``e`` into the estimator's tracking term (zero after a missing
    sample), the step's time and counters. Returns :data:`OK` or :data:`OK_MISSING`."""
    est = s.estimator
    clock = s.clock[0]
    clock.last_t = t
    clock.has_t = 1
    W, e_next, e = est.tracking_W, est.tracking_e, s.scratch_e
    m, p = W.shape
    if missing:
        for r in range(m):
            e_next[r] = 0.0
            for k in range(p):
                W[r, k] = 0.0
        clock.missing += 1
        return OK_MISSING
    B, tau, error = s.B, s.tau, s.error
    n = tau.shape[0]
    for r in range(m):
        e_next[r] = e[r]
        error[r] = e[r]
        for k in range(p):
            W[r, k] = 0.0
    for r in s.position_rows:
        for k in range(p):
            value = 0.0
            for j in range(n):
                value += B[r, k, j] * tau[j]
            W[r, k] = value  # W(q, tau) = B tau (zero on the orientation rows)
    return OK


@njit(cache=True)
def controller_step(s, t, q, J6, K, H, x, xd, xd_dot, R, R_d) -> int:  # type: ignore[no-untyped-def]  # noqa: E501
    """One step of :meth:`adaptkin.control.controller.AdaptiveController.step` (module
    docstring); ``tau`` is left in ``s.tau``. Returns a status code.

    Args:
        s: The controller's state.
        t: Time [s].
        q: Full configuration (nq,).
        J6, K, H: The Pinocchio pass at ``q``: frame Jacobian (6, nv), frame kinematic
            regressor, frame pose (4, 4) (:meth:`KinematicRegressor.pinocchio_pass`).
        x: Measured task vector (m,) (NaN: missing; orientation rows ignored).
        xd, xd_dot: Desired task vector and velocity (m,).
        R, R_d: Measured and desired rotations (3, 3) (ignored without orientation rows).
    """
    status = step_validate(s, t, q, x, xd, xd_dot, R, R_d)
    if status > OK_MISSING:
        return status
    missing = status == OK_MISSING
    step_regressor(s, J6, K, H)
    step_orientation(s, R, R_d)
    if missing:
        step_predicted_error(s, xd)
    else:
        step_net_measurement(s, x)
        if estimator_record(s.estimator, t, s.scratch_x_net, s.Y) == ESTIMATOR_NEED_GROW:
            return NEED_GROW  # nothing but outputs and scratch has changed
        estimator_update(s.estimator, t)
        step_measured_error(s, xd)
    step_command(s, xd_dot)
    return step_tracking_term(s, t, missing)


#: The inputs' types of the compiled entry point: any float64 array of the right dimension
#: (layout ``A``), so that no caller's array layout triggers another compilation.
_INPUTS = (
    types.float64, types.float64[:], types.float64[:, :], types.float64[:, :],
    types.float64[:, :], types.float64[:], types.float64[:], types.float64[:],
    types.float64[:, :], types.float64[:, :],
)  # fmt: skip
_ENTRY_POINTS: dict[Any, Callable[..., int]] = {}


def step_entry_point(state: Any) -> Callable[..., int]:
    """:func:`controller_step` compiled for ``state``'s type and the inputs' types above, as its
    direct entry point (numba's dispatcher resolves the argument types at every call, about
    0.6 us; the entry point skips that). Call it with exactly those types: float64 arrays of
    the right dimensions, a float time."""
    key = state._numba_type_
    entry = _ENTRY_POINTS.get(key)
    if entry is None:
        signature = (key, *_INPUTS)
        controller_step.compile(signature)
        entry = controller_step.overloads[signature].entry_point  # type: ignore[attr-defined]
        _ENTRY_POINTS[key] = entry
    return entry
