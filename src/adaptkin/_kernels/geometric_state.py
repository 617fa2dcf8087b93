r"""The typed state of the full-model controller's compiled step.

:class:`GeometricArrays` holds the estimator's state (:class:`adaptkin._kernels.state.
EstimatorArrays`), the linearisation maps of :class:`adaptkin.model.geometric_model.
Linearization` (``A``, ``C``, base, marker), the task's rows and columns, one step's outputs
and the control law's scratch; :class:`GeometricState` is its ``structref`` view (same arrays).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba.experimental import structref

from .state import EstimatorArrays, _Struct, cached_constructor, estimator_struct

__all__ = ["GEOMETRIC_CLOCK", "GEOMETRIC_CONFIG", "GeometricArrays", "geometric_struct"]

#: Constants (one record).
GEOMETRIC_CONFIG = np.dtype(
    [("singular_threshold", "f8"), ("max_damping", "f8"), ("orientation_weight", "f8")]
)
#: Outputs kept between steps (one record).
GEOMETRIC_CLOCK = np.dtype([("sigma_min", "f8")])


@dataclass
class GeometricArrays:
    """The full-model controller's state (m task rows, n joints, p parameters).

    Attributes:
        estimator: The estimator's arrays.
        config, clock: :data:`GEOMETRIC_CONFIG`, :data:`GEOMETRIC_CLOCK`.
        control_gain: ``K_e`` (m,) [1/s].
        rows: Task rows (0-2 position, 3-5 orientation), int (m,).
        vcols: Velocity index of each active joint, int (n,).
        lin_theta: The linearisation point ``theta_L`` (p,).
        A_host, A_block, C, base_R, base_t, marker, marker_columns, base_t_columns,
            base_w_columns, Jr_base:
            The linearisation's maps (:class:`adaptkin.model.geometric_model.Linearization`).
        scale_columns, scale_values: The gravity compliances' columns, int (n_c,), and their
            gravity torques [Nm] at the last ``q`` (n_c,): the kernel's offset-like columns
            scaled by them are the compliances' (:class:`adaptkin.model.geometric_model.
            Linearization`); empty for a rigid model.
        x, R, Y6, Jq: The model's prediction at the last ``q``: point (3,) [m], orientation,
            ``d(x, phi_R)/d theta`` (6, p), ``d(x, phi_R)/dq`` (6, nv).
        Y, x_net: The estimator's input on the task rows (m, p), (m,).
        Jt: The task Jacobian of law (6) (m, n).
        scratch_null: A redundant task's (n > m) null-space velocity ``z`` (n,) [rad/s]
            (:func:`adaptkin._kernels.control.redundant_command`); unused by a square task.
        tau: The last command (n,) [rad/s].
        error: The last tracking error (m,) [m, rad].
    """

    estimator: EstimatorArrays
    config: np.ndarray
    clock: np.ndarray
    control_gain: np.ndarray
    rows: np.ndarray
    vcols: np.ndarray
    lin_theta: np.ndarray
    A_host: np.ndarray
    A_block: np.ndarray
    C: np.ndarray
    base_R: np.ndarray
    base_t: np.ndarray
    marker: np.ndarray
    marker_columns: np.ndarray
    base_t_columns: np.ndarray
    base_w_columns: np.ndarray
    Jr_base: np.ndarray
    scale_columns: np.ndarray
    scale_values: np.ndarray
    x: np.ndarray
    R: np.ndarray
    Y6: np.ndarray
    Jq: np.ndarray
    Y: np.ndarray
    x_net: np.ndarray
    Jt: np.ndarray
    scratch_null: np.ndarray
    tau: np.ndarray
    error: np.ndarray
    scratch_xi: np.ndarray
    scratch_point: np.ndarray
    scratch_orientation: np.ndarray
    scratch_R: np.ndarray
    scratch_rot: np.ndarray
    scratch_rhs: np.ndarray
    scratch_lu: np.ndarray
    scratch_pivots: np.ndarray
    scratch_svd: np.ndarray
    scratch_mm: np.ndarray
    scratch_mm2: np.ndarray
    scratch_y: np.ndarray
    scratch_Y: np.ndarray
    scratch_x_net: np.ndarray

    @classmethod
    def allocate(
        cls, estimator: EstimatorArrays, rows: np.ndarray, vcols: np.ndarray, p: int, nv: int
    ) -> GeometricArrays:
        """Zeroed arrays for the task ``rows`` x ``vcols`` (the maps are left to fill)."""
        m, n = len(rows), len(vcols)
        f = np.zeros
        i = lambda *shape: np.zeros(shape, dtype=np.int64)  # noqa: E731
        return cls(
            estimator=estimator, config=np.zeros(1, GEOMETRIC_CONFIG),
            clock=np.full(1, np.nan, GEOMETRIC_CLOCK), control_gain=f(m),
            rows=np.array(rows, dtype=np.int64), vcols=np.array(vcols, dtype=np.int64),
            lin_theta=f(p), A_host=i(p), A_block=f((p, 6)), C=f((6, p)), base_R=np.eye(3),
            base_t=f(3),
            marker=f(3), marker_columns=i(0, 2), base_t_columns=i(0, 2),
            base_w_columns=i(0, 2), Jr_base=np.eye(3), scale_columns=i(0), scale_values=f(0),
            x=f(3), R=np.eye(3), Y6=f((6, p)), Jq=f((6, nv)), Y=f((m, p)), x_net=f(m),
            Jt=f((m, n)), scratch_null=f(n), tau=f(n), error=f(m),
            scratch_xi=f((6, p)), scratch_point=f(3), scratch_orientation=np.eye(3),
            scratch_R=f((3, 3)), scratch_rot=f(3), scratch_rhs=f(m), scratch_lu=f((m, m)),
            scratch_pivots=i(m), scratch_svd=f((m, m)), scratch_mm=f((m, m)),
            scratch_mm2=f((m, m)), scratch_y=f(m), scratch_Y=f((m, p)), scratch_x_net=f(m),
        )  # fmt: skip


@structref.register
class GeometricStateType(_Struct):
    """numba type of :class:`GeometricState`."""


class GeometricState(structref.StructRefProxy):
    """:class:`GeometricArrays` as the compiled kernels see it."""


GEOMETRIC_FIELDS = tuple(f.name for f in fields(GeometricArrays))
structref.define_proxy(GeometricState, GeometricStateType, list(GEOMETRIC_FIELDS))


def geometric_struct(arrays: GeometricArrays) -> GeometricState:
    """The kernel's view of ``arrays`` (shares their memory; the estimator's too)."""
    values = [getattr(arrays, name) for name in GEOMETRIC_FIELDS]
    values[0] = estimator_struct(arrays.estimator)
    return _new_geometric(*values)  # type: ignore[no-any-return]


_new_geometric = cached_constructor(GeometricState, GEOMETRIC_FIELDS, globals())
