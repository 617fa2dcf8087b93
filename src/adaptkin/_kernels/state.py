r"""The typed state of the compiled estimator and controller steps.

Two dataclasses of named numpy arrays hold everything a step reads and writes:
:class:`EstimatorArrays` (window ring, outlier gate, information (stack or sum), cached operator
of update law (11), the estimate) and :class:`ControllerArrays` (an ``EstimatorArrays`` plus the
regressor maps, the outputs of one step and the scratch of control law (6)). The dataclass is
the owner: saving and restoring walks its fields
(:mod:`adaptkin._kernels.state_dict`), with no per-field code.

The kernels take the same state as a numba ``structref`` (:class:`EstimatorState`,
:class:`ControllerState`) built over the *same* arrays (:func:`estimator_struct`,
:func:`controller_struct`): no copy, no offsets; a field is read as ``state.phi`` in compiled
code and ``arrays.phi`` in Python. Scalars live in one-element record arrays (``config``:
constants; ``clock``: counters and times) whose fields are named, ``state.clock[0].last_t``.

Fields named ``scratch_*`` are work space: never saved, never read before written in a step.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import njit, types
from numba.experimental import structref

#: Constants of the estimator (one record).
ESTIMATOR_CONFIG = np.dtype(
    [
        ("learning_gain", "f8"),  # k_cl of update law (11)
        ("window", "f8"),  # dt_w [s] of the window integrals (12)-(13)
        ("record_interval", "f8"),  # least time between two windows formed [s]
        ("max_window_ratio", "f8"),  # longest window formed, in units of dt_w
        ("min_excitation2", "f8"),  # smallest ||W_i||_F^2 recorded
        ("gate_ratio", "f8"),  # outlier gate: reject above ratio * median residual
        ("gate_floor", "f8"),  # outlier gate: smallest scale [m]
        ("update_interval", "f8"),  # least time between two steps of update law (11) [s]
        ("information_sum", "i8"),  # 1: information sum, 0: history stack
        ("absolute_points", "i8"),  # 1: offer each window's end sample as an absolute point
        ("gate_on", "i8"),  # 1: windows pass the outlier gate before being offered
        ("gate_warmup", "i8"),  # windows seen before the gate accepts any
    ]
)
#: Times and counters of the estimator (one record).
ESTIMATOR_CLOCK = np.dtype(
    [
        ("last_update_t", "f8"),  # time of the last update of phi [s]
        ("pending_t", "f8"),  # time of the pending absolute point [s]
        ("has_update", "i8"),  # 1 once a sample has been observed
        ("pending", "i8"),  # 1: an absolute point waits to be offered at the next sample
        ("offers", "i8"),  # points offered to the information (after the gate)
        ("window_status", "i8"),  # of the last sample: WINDOW_NONE / _ACCEPTED / _REJECTED
    ]
)
#: Constants of the controller (one record).
CONTROLLER_CONFIG = np.dtype(
    [
        ("singular_threshold", "f8"),  # damp law (6) below this sigma_min(Jhat)
        ("max_damping", "f8"),  # damping reached at a singular Jhat
        ("has_velocity_limit", "i8"),  # 1: clip tau to max_joint_velocity
    ]
)
#: Times and counters of the controller (one record).
CONTROLLER_CLOCK = np.dtype(
    [
        ("last_t", "f8"),  # time of the last step [s]
        ("sigma_min", "f8"),  # sigma_min(Jhat) of the last step (when sigma_known)
        ("has_t", "i8"),  # 1 after the first step
        ("sigma_known", "i8"),  # 1: sigma_min holds the value for the last Jhat
        ("clipped", "i8"),  # 1: the last tau was clipped
        ("missing", "i8"),  # steps without a measurement
    ]
)

#: ``clock.window_status`` after a sample: no window formed, one offered, one rejected by the gate.
WINDOW_NONE, WINDOW_ACCEPTED, WINDOW_REJECTED = 0, 1, 2


#: Rows of a new window ring (samples in one window); it doubles when needed.
RING_ROWS = 32


def stack_work_size(n_params: int, capacity: int) -> int:
    """Floats of scratch the stack's swap scoring needs (``bounds``, three (p, p) matrices)."""
    return 3 * n_params * n_params + 3 * capacity + 8


@dataclass
class EstimatorArrays:
    """The estimator's state (m task rows, p parameters, N stack slots, C ring rows).

    Attributes:
        config: Constants, :data:`ESTIMATOR_CONFIG`.
        clock: Times and counters, :data:`ESTIMATOR_CLOCK`.
        gamma: Adaptation gains ``Gamma`` (p,).
        lower, upper: Bounds (p,) of the projection (footnote 3) [m or rad].
        rows: Rows of the points that can be non-zero (the position rows), int (r,).
        phi_initial: ``phihat(0)`` (p,), what a reset returns to.
        phi: The estimate ``phihat`` (p,).
        tracking_W, tracking_e: ``W(q, tau)`` (m, p) [1/s] and ``e`` (m,) [m] of the tracking
            term ``-Gamma W^T e`` in the next update (zero without a controller in the loop).
        ring: Window samples, rows ``[t, x_net, Y.ravel()]`` (C, 1 + m + m p).
        window_span: ``[start, length]`` of the ring's samples, int (2,).
        window_last_t: ``[t]`` [s] of the last window formed (1,).
        pending_x, pending_Y: The absolute point ``(x_net, Y)`` to offer at the next sample.
        stack_W, stack_X, stack_t: History-stack points ``W_i`` (N, m, p), ``X_i`` (N, m),
            end times (N,) [s] (N = 0 for the information sum).
        stack_gram, stack_moment: ``W_i^T W_i`` (N, p, p) and ``W_i^T X_i`` (N, p).
        S, b: Information ``sum W_i^T W_i`` (p, p) and ``sum W_i^T X_i`` (p,).
        bound_v, bound_wv2: Unit vector ``v`` (p,) of the swap bounds and ``|W_j v|^2`` (N,).
        stack_eig: ``[lambda_min(S), v^T S v]`` (2,).
        stack_counts: ``[count, version]``, int (2,); version counts changes of ``S``, ``b``.
        gate_residuals, gate_counts: The gate's residual ring (memory,) [m] and
            ``[seen, rejected, next, length]``, int (4,).
        op_A, op_c, op_G, op_h, op_key: The cached implicit operator of update law (11):
            ``A = (I + h k_cl Gamma S)^-1``, ``c = h k_cl A Gamma b``, ``G = h A Gamma`` for
            ``op_h = [h]`` and ``op_key = [version, built]``.
    """

    config: np.ndarray
    clock: np.ndarray
    gamma: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rows: np.ndarray
    phi_initial: np.ndarray
    phi: np.ndarray
    tracking_W: np.ndarray
    tracking_e: np.ndarray
    ring: np.ndarray
    window_span: np.ndarray
    window_last_t: np.ndarray
    pending_x: np.ndarray
    pending_Y: np.ndarray
    stack_W: np.ndarray
    stack_X: np.ndarray
    stack_t: np.ndarray
    stack_gram: np.ndarray
    stack_moment: np.ndarray
    S: np.ndarray
    b: np.ndarray
    bound_v: np.ndarray
    bound_wv2: np.ndarray
    stack_eig: np.ndarray
    stack_counts: np.ndarray
    gate_residuals: np.ndarray
    gate_counts: np.ndarray
    op_A: np.ndarray
    op_c: np.ndarray
    op_G: np.ndarray
    op_h: np.ndarray
    op_key: np.ndarray
    scratch_stack: np.ndarray
    scratch_window_W: np.ndarray
    scratch_window_X: np.ndarray
    scratch_lhs: np.ndarray
    scratch_spd: np.ndarray
    scratch_lu: np.ndarray
    scratch_pivots: np.ndarray
    scratch_column: np.ndarray
    scratch_wte: np.ndarray
    scratch_rhs: np.ndarray
    scratch_phi: np.ndarray

    @classmethod
    def allocate(
        cls, m: int, p: int, capacity: int, rows: np.ndarray, gate_memory: int, ring_rows: int
    ) -> EstimatorArrays:
        """Zeroed arrays for ``m`` rows, ``p`` parameters, ``capacity`` stack slots."""
        N = capacity
        f, i = np.zeros, (lambda *shape: np.zeros(shape, dtype=np.int64))
        arrays = cls(
            config=np.zeros(1, ESTIMATOR_CONFIG),
            clock=np.zeros(1, ESTIMATOR_CLOCK),
            gamma=f(p), lower=f(p), upper=f(p), rows=np.array(rows, dtype=np.int64),
            phi_initial=f(p), phi=f(p), tracking_W=f((m, p)), tracking_e=f(m),
            ring=f((ring_rows, 1 + m + m * p)), window_span=i(2), window_last_t=f(1),
            pending_x=f(m), pending_Y=f((m, p)),
            stack_W=f((N, m, p)), stack_X=f((N, m)), stack_t=np.full(N, np.nan),
            stack_gram=f((N, p, p)), stack_moment=f((N, p)), S=f((p, p)), b=f(p),
            bound_v=f(p), bound_wv2=f(N), stack_eig=f(2), stack_counts=i(2),
            gate_residuals=f(gate_memory), gate_counts=i(4),
            op_A=f((p, p)), op_c=f(p), op_G=f((p, p)), op_h=f(1), op_key=i(2),
            scratch_stack=f(stack_work_size(p, N)), scratch_window_W=f((m, p)),
            scratch_window_X=f(m), scratch_lhs=f((p, p)), scratch_spd=f((p, p)),
            scratch_lu=f((p, p)), scratch_pivots=i(p), scratch_column=f(p), scratch_wte=f(p),
            scratch_rhs=f(p), scratch_phi=f(p),
        )  # fmt: skip
        arrays.window_last_t[0] = -np.inf
        arrays.op_key[:] = [-1, 0]
        return arrays


@dataclass
class ControllerArrays:
    """The controller's state: the estimator's, the regressor maps, one step's outputs.

    Attributes:
        estimator: The estimator's arrays.
        config: Constants, :data:`CONTROLLER_CONFIG`.
        clock: Times and counters, :data:`CONTROLLER_CLOCK`.
        control_gain: ``K_e`` (m,) [1/s].
        max_joint_velocity: Limit on ``|tau|`` (n,) [rad/s] (used when configured).
        kcol, u, moves, task_rows, task_vcols, phi0: The regressor maps
            (:class:`adaptkin.model.regressor.RegressorMaps`).
        orientation_rows, orientation_axes: Task rows that are orientation, and their axis.
        position_rows: Task rows that are position.
        x_nominal, Y, c, J, B: The regressor at the last ``q`` (:class:`Kinematics`).
        Jhat: ``J(q; phihat)`` of eq. (7) at the last step (m, n).
        tau: The last command (n,) [rad/s].
        error: Tracking error ``e`` of the last measured sample (m,) [m, rad].
        scratch_null: Redundant tasks (n > m): the joint velocity ``z`` (n,) [rad/s] whose
            null-space part the step adds (:func:`adaptkin._kernels.control.redundant_command`);
            an input of the step, written by :meth:`AdaptiveController.step` before each call
            (zero unless given), never saved.
    """

    estimator: EstimatorArrays
    config: np.ndarray
    clock: np.ndarray
    control_gain: np.ndarray
    max_joint_velocity: np.ndarray
    kcol: np.ndarray
    u: np.ndarray
    moves: np.ndarray
    task_rows: np.ndarray
    task_vcols: np.ndarray
    phi0: np.ndarray
    orientation_rows: np.ndarray
    orientation_axes: np.ndarray
    position_rows: np.ndarray
    x_nominal: np.ndarray
    Y: np.ndarray
    c: np.ndarray
    J: np.ndarray
    B: np.ndarray
    Jhat: np.ndarray
    tau: np.ndarray
    error: np.ndarray
    scratch_x: np.ndarray
    scratch_x_net: np.ndarray
    scratch_e: np.ndarray
    scratch_rhs: np.ndarray
    scratch_lu: np.ndarray
    scratch_pivots: np.ndarray
    scratch_svd: np.ndarray
    scratch_mm: np.ndarray
    scratch_mm2: np.ndarray
    scratch_y: np.ndarray
    scratch_R: np.ndarray
    scratch_rot: np.ndarray
    scratch_null: np.ndarray

    @classmethod
    def allocate(cls, estimator: EstimatorArrays, m: int, n: int, p: int) -> ControllerArrays:
        """Zeroed arrays around ``estimator`` for an (m, n) task and p parameters (the maps
        are left to fill)."""
        f = np.zeros
        i = lambda *shape: np.zeros(shape, dtype=np.int64)  # noqa: E731
        return cls(
            estimator=estimator,
            config=np.zeros(1, CONTROLLER_CONFIG), clock=np.zeros(1, CONTROLLER_CLOCK),
            control_gain=f(m), max_joint_velocity=f(n),
            kcol=i(p), u=f((p, 3)), moves=f((p, n)), task_rows=i(m), task_vcols=i(n),
            phi0=f(p), orientation_rows=i(0), orientation_axes=i(0), position_rows=i(0),
            x_nominal=f(m), Y=f((m, p)), c=f(m), J=f((m, n)), B=f((m, p, n)), Jhat=f((m, n)),
            tau=f(n), error=f(m),
            scratch_x=f(m), scratch_x_net=f(m), scratch_e=f(m), scratch_rhs=f(m),
            scratch_lu=f((m, m)), scratch_pivots=i(m), scratch_svd=f((m, m)),
            scratch_mm=f((m, m)), scratch_mm2=f((m, m)), scratch_y=f(m), scratch_R=f((3, 3)),
            scratch_rot=f(3), scratch_null=f(n),
        )  # fmt: skip


# ------------------------------------------------------------------------ the kernel types
class _Struct(types.StructRef):
    def preprocess_fields(self, fields: Any) -> tuple[tuple[str, Any], ...]:
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


@structref.register
class EstimatorStateType(_Struct):
    """numba type of :class:`EstimatorState`."""


@structref.register
class ControllerStateType(_Struct):
    """numba type of :class:`ControllerState`."""


class EstimatorState(structref.StructRefProxy):
    """:class:`EstimatorArrays` as the compiled kernels see it (same arrays, same names)."""


class ControllerState(structref.StructRefProxy):
    """:class:`ControllerArrays` as the compiled kernels see it (same arrays, same names)."""


ESTIMATOR_FIELDS = tuple(f.name for f in fields(EstimatorArrays))
CONTROLLER_FIELDS = tuple(f.name for f in fields(ControllerArrays))
structref.define_proxy(EstimatorState, EstimatorStateType, list(ESTIMATOR_FIELDS))
structref.define_proxy(ControllerState, ControllerStateType, list(CONTROLLER_FIELDS))


def cached_constructor(proxy: type, fields_: tuple[str, ...], namespace: dict[str, Any]) -> Any:
    """A compiled, disk-cached constructor of ``proxy`` from its fields in order.

    ``structref.define_proxy``'s own constructor is compiled afresh in every process (about
    1 s); this one is compiled once and cached (``cache=True``) like the kernels. It is
    defined in the module whose ``globals()`` are ``namespace`` (the one that defines
    ``proxy``), under that module's file name, so that numba's cache can locate and reload it
    like any function of the module.
    """
    arguments = ", ".join(fields_)
    name = f"construct_{proxy.__name__}"
    source = f"def {name}({arguments}):\n    return {proxy.__name__}({arguments})\n"
    exec(compile(source, namespace["__file__"], "exec"), namespace)  # noqa: S102
    return njit(cache=True)(namespace[name])


def estimator_struct(arrays: EstimatorArrays) -> EstimatorState:
    """The kernel's view of ``arrays`` (shares their memory)."""
    return _new_estimator(*(getattr(arrays, name) for name in ESTIMATOR_FIELDS))  # type: ignore[no-any-return]


def controller_struct(arrays: ControllerArrays) -> ControllerState:
    """The kernel's view of ``arrays`` (shares their memory; the estimator's too)."""
    values = [getattr(arrays, name) for name in CONTROLLER_FIELDS]
    values[0] = estimator_struct(arrays.estimator)
    return _new_controller(*values)  # type: ignore[no-any-return]


_new_estimator = cached_constructor(EstimatorState, ESTIMATOR_FIELDS, globals())
_new_controller = cached_constructor(ControllerState, CONTROLLER_FIELDS, globals())
