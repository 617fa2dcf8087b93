r"""The fused control step: validation, regressor, window and stack, update law (11), law (6).

One call per sample on the controller's two buffers (:class:`Layout`): ``f`` (float64) holds
constants, estimate, stack, cache and scratch; ``i`` (int64) holds the offsets of ``f``'s blocks,
index arrays and counters. The equations and their order are those documented in
:mod:`adaptkin.control.controller`; this module only says where each quantity lives.

Status codes returned by :func:`controller_step`: :data:`OK` (measured sample),
:data:`OK_MISSING` (no measurement: command from the prediction), or an error (nothing
changed): :data:`ERR_TIME`, :data:`ERR_Q`, :data:`ERR_X_INFINITE`, :data:`ERR_XD`,
:data:`ERR_XD_DOT`, :data:`ERR_ROTATION`, and :data:`NEED_GROW` (the window ring is full: grow it
and call again).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .linalg import (
    cholesky,
    cholesky_solve,
    inverse_frobenius2,
    log3,
    lu_apply,
    lu_factor,
    lu_inverse,
    lu_solve,
    smallest_singular_value,
)
from .regressor import regressor_eval
from .stack import DUE, GROW, gate_accept, stack_consider, sum_consider, window_push

OK, OK_MISSING = 0, 1
ERR_TIME, ERR_Q, ERR_X_INFINITE, ERR_XD, ERR_XD_DOT, ERR_ROTATION, NEED_GROW = 2, 3, 4, 5, 6, 7, 8

#: Float blocks of ``f``, in layout order; each name's index in ``i`` holds its offset.
FLOAT_BLOCKS = (
    "ke", "gamma", "lower", "upper", "phi0", "vmax", "u", "moves",
    "phi", "last_e", "last_W", "error", "x_nom", "Y", "c", "J", "B", "tau",
    "pend_x", "pend_Y",
    "st_W", "st_X", "st_t", "st_gram", "st_mom", "S", "b", "v", "wv2", "sf",
    "A", "cu", "G", "uf", "wf", "gate_r", "scal",
    "w_stack", "w_lu", "w_col", "w_x", "w_e", "w_rhs", "w_Wwin", "w_Xwin",
    "w_Jhat", "w_svd", "w_mm", "w_mm2", "w_y", "w_lhs", "w_p", "w_p2", "w_p3", "w_R", "w_rot",
    "prof",
)  # fmt: skip
#: Integer blocks of ``i`` after the offsets.
INT_BLOCKS = (
    "rows", "vcols", "kcol", "ori_rows", "ori_axes", "si", "ui", "wi", "gi", "iscal", "w_piv",
    "pos_rows",
)  # fmt: skip

F = {name: k for k, name in enumerate(FLOAT_BLOCKS)}
I_OFFSET = len(FLOAT_BLOCKS)
IB = {name: I_OFFSET + k for k, name in enumerate(INT_BLOCKS)}

# indices into the "scal" float block
SC_LAST_T, SC_LAST_UPDATE_T, SC_PEND_T, SC_SIGMA = 0, 1, 2, 3
SC_KCL, SC_WINDOW, SC_RECORD, SC_MAXRATIO, SC_MINEXC2 = 4, 5, 6, 7, 8
SC_THRESH, SC_MAXDAMP, SC_GATE_RATIO, SC_GATE_FLOOR = 9, 10, 11, 12
N_SCAL = 13
# indices into the "prof" float block: processor cycles spent in each part of the kernel,
# summed over calls (read by adaptkin.apps.bench; a cycle counter read costs some 10 ns)
PR_REGRESSOR, PR_STACK, PR_UPDATE, PR_COMMAND, PR_TOTAL = 0, 1, 2, 3, 4
N_PROF = 5
# indices into the "iscal" int block
IS_M, IS_P, IS_N, IS_HAS_T, IS_HAS_UPDATE, IS_PENDING, IS_MISSING, IS_CLIPPED = range(8)
IS_INFO_SUM, IS_ABSOLUTE, IS_HAS_VMAX, IS_GATE_ON, IS_GATE_WARMUP, IS_OFFERS = range(8, 14)
IS_SIGMA_KNOWN = 14  # 1 when scal[SC_SIGMA] holds sigma_min of the last step's Jhat
N_ISCAL = 15

# Offsets' positions in ``i``, by block name (numba freezes these module ints at compile time)
_F_KE, _F_GAMMA, _F_LOWER, _F_UPPER, _F_PHI0, _F_VMAX, _F_U, _F_MOVES = (
    F[n] for n in ("ke", "gamma", "lower", "upper", "phi0", "vmax", "u", "moves")
)
_F_PHI, _F_LAST_E, _F_LAST_W, _F_ERROR, _F_XNOM, _F_Y, _F_C, _F_J, _F_B, _F_TAU = (
    F[n] for n in ("phi", "last_e", "last_W", "error", "x_nom", "Y", "c", "J", "B", "tau")
)
_F_PEND_X, _F_PEND_Y = F["pend_x"], F["pend_Y"]
_F_ST_W, _F_ST_X, _F_ST_T, _F_ST_GRAM, _F_ST_MOM, _F_S, _F_BV, _F_V, _F_WV2, _F_SF = (
    F[n] for n in ("st_W", "st_X", "st_t", "st_gram", "st_mom", "S", "b", "v", "wv2", "sf")
)
_F_A, _F_CU, _F_G, _F_UF, _F_WF, _F_GATE_R, _F_SCAL = (
    F[n] for n in ("A", "cu", "G", "uf", "wf", "gate_r", "scal")
)
_F_WSTACK, _F_WLU, _F_WCOL, _F_WX, _F_WE, _F_WRHS, _F_WWWIN, _F_WXWIN = (
    F[n] for n in ("w_stack", "w_lu", "w_col", "w_x", "w_e", "w_rhs", "w_Wwin", "w_Xwin")
)
_F_WJHAT, _F_WSVD, _F_WMM, _F_WMM2, _F_WY, _F_WLHS, _F_WP, _F_WP2, _F_WP3, _F_WR, _F_WROT = (
    F[n]
    for n in ("w_Jhat", "w_svd", "w_mm", "w_mm2", "w_y", "w_lhs", "w_p", "w_p2", "w_p3", "w_R",
              "w_rot")
)  # fmt: skip
_F_PROF = F["prof"]
_I_ROWS, _I_VCOLS, _I_KCOL, _I_ORI_ROWS, _I_ORI_AXES, _I_SI, _I_UI, _I_WI = (
    IB[n] for n in ("rows", "vcols", "kcol", "ori_rows", "ori_axes", "si", "ui", "wi")
)
_I_GI, _I_ISCAL, _I_WPIV, _I_POS_ROWS = (IB[n] for n in ("gi", "iscal", "w_piv", "pos_rows"))


class Layout:
    """Sizes and offsets of the two buffers for given dimensions.

    Args:
        m, p, n: Task rows, parameters, active joints.
        capacity: History-stack points N (0 for the information sum).
        n_orientation: Orientation rows of the task.
        gate_memory: Residuals kept by the outlier gate (>= 1).
    """

    def __init__(
        self, m: int, p: int, n: int, capacity: int, n_orientation: int, gate_memory: int
    ) -> None:
        q = max(m, p)
        N = capacity
        self.float_shapes: dict[str, tuple[int, ...]] = {
            "ke": (m,), "gamma": (p,), "lower": (p,), "upper": (p,), "phi0": (p,), "vmax": (n,),
            "u": (p, 3), "moves": (p, n),
            "phi": (p,), "last_e": (m,), "last_W": (m, p), "error": (m,), "x_nom": (m,),
            "Y": (m, p), "c": (m,), "J": (m, n), "B": (m, p, n), "tau": (n,),
            "pend_x": (m,), "pend_Y": (m, p),
            "st_W": (N, m, p), "st_X": (N, m), "st_t": (N,), "st_gram": (N, p, p),
            "st_mom": (N, p), "S": (p, p), "b": (p,), "v": (p,), "wv2": (N,), "sf": (2,),
            "A": (p, p), "cu": (p,), "G": (p, p), "uf": (1,), "wf": (1,),
            "gate_r": (gate_memory,), "scal": (N_SCAL,),
            "w_stack": (3 * p * p + 3 * N + 8,), "w_lu": (q, q), "w_col": (q,),
            "w_x": (m,), "w_e": (m,), "w_rhs": (m,), "w_Wwin": (m, p), "w_Xwin": (m,),
            "w_Jhat": (m, n), "w_svd": (m, m), "w_mm": (m, m), "w_mm2": (m, m), "w_y": (m,),
            "w_lhs": (p, p), "w_p": (p,), "w_p2": (p,), "w_p3": (p,), "w_R": (3, 3),
            "w_rot": (3,), "prof": (N_PROF,),
        }  # fmt: skip
        self.int_shapes: dict[str, tuple[int, ...]] = {
            "rows": (m,), "vcols": (n,), "kcol": (p,), "ori_rows": (n_orientation,),
            "ori_axes": (n_orientation,), "si": (2,), "ui": (2,), "wi": (2,), "gi": (4,),
            "iscal": (N_ISCAL,), "w_piv": (q,), "pos_rows": (m - n_orientation,),
        }  # fmt: skip
        assert tuple(self.float_shapes) == FLOAT_BLOCKS
        assert tuple(self.int_shapes) == INT_BLOCKS

    def allocate(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``(f, i, views)``: zeroed buffers with offsets written, and a view per block name
        (int blocks under their own names)."""
        offsets, total = [], 0
        for shape in self.float_shapes.values():
            offsets.append(total)
            total += int(np.prod(shape))
        f = np.zeros(max(total, 1))
        int_offsets, int_total = [], I_OFFSET + len(INT_BLOCKS)
        for shape in self.int_shapes.values():
            int_offsets.append(int_total)
            int_total += int(np.prod(shape))
        i = np.zeros(int_total, dtype=np.int64)
        i[:I_OFFSET] = offsets
        i[I_OFFSET : I_OFFSET + len(INT_BLOCKS)] = int_offsets
        views: dict[str, np.ndarray] = {}
        for offset, (name, shape) in zip(offsets, self.float_shapes.items(), strict=True):
            views[name] = f[offset : offset + int(np.prod(shape))].reshape(shape)
        for offset, (name, shape) in zip(int_offsets, self.int_shapes.items(), strict=True):
            views[name] = i[offset : offset + int(np.prod(shape))].reshape(shape)
        return f, i, views


def _void_pointer_typing(typingctx, address):  # type: ignore[no-untyped-def]
    """``(void *) address`` (for :func:`numba.carray`)."""
    signature = types.voidptr(address)

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return signature, codegen


_void_pointer: Any = intrinsic(_void_pointer_typing)


def _cycles_typing(typingctx):  # type: ignore[no-untyped-def]
    """The processor's cycle counter (LLVM ``readcyclecounter``; 0 where there is none)."""
    signature = types.int64()

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.IntType(64), []), "llvm.readcyclecounter"
        )
        return builder.call(function, [])

    return signature, codegen


cycles: Any = intrinsic(_cycles_typing)


# Views of a block of ``f`` (float64) or ``i`` (int64) at the offset stored in ``i[k]``, as
# ``numba.carray`` on a raw pointer: no reference counting (a slice-and-reshape view costs some
# 30 ns, and a step takes some 60 views). They never leave the kernel, whose arguments keep the
# buffers alive.
@njit(cache=True)
def _v1(f: np.ndarray, i: np.ndarray, k: int, n: int) -> np.ndarray:
    return carray(_void_pointer(f.ctypes.data + 8 * i[k]), (n,), np.float64)


@njit(cache=True)
def _v2(f: np.ndarray, i: np.ndarray, k: int, a: int, b: int) -> np.ndarray:
    return carray(_void_pointer(f.ctypes.data + 8 * i[k]), (a, b), np.float64)


@njit(cache=True)
def _v3(f: np.ndarray, i: np.ndarray, k: int, a: int, b: int, c: int) -> np.ndarray:
    return carray(_void_pointer(f.ctypes.data + 8 * i[k]), (a, b, c), np.float64)


@njit(cache=True)
def _iv(i: np.ndarray, k: int, n: int) -> np.ndarray:
    return carray(_void_pointer(i.ctypes.data + 8 * i[k]), (n,), np.int64)


@njit(cache=True)
def _v2_from(work: np.ndarray, p: int) -> np.ndarray:
    """The first ``p * p`` entries of the 2-D scratch ``work`` as a (p, p) array."""
    return carray(_void_pointer(work.ctypes.data), (p, p), np.float64)


@njit(cache=True)
def implicit_update(
    A: np.ndarray,
    cu: np.ndarray,
    G: np.ndarray,
    uf: np.ndarray,
    ui: np.ndarray,
    gamma: np.ndarray,
    learning_gain: float,
    phi: np.ndarray,
    h: float,
    W: np.ndarray,
    e: np.ndarray,
    S: np.ndarray,
    b: np.ndarray,
    version: int,
    lhs: np.ndarray,
    lu_work: np.ndarray,
    pivots: np.ndarray,
    column: np.ndarray,
    wte: np.ndarray,
    rhs: np.ndarray,
    out: np.ndarray,
) -> None:
    r"""``out = phihat+`` of update law (11) stepped implicitly over ``h`` (before projection):
    ``(I + h k_cl Gamma S) phihat+ = phihat + h (-Gamma W^T e + k_cl Gamma b)``.

    The operator ``A = (I + h k_cl Gamma S)^-1``, ``cu = h k_cl A Gamma b``, ``G = h A Gamma``
    is cached for ``(version, h)`` (``ui = [version, built]``, ``uf = [h]``; ``h`` within 1e-9
    relative): a step with a new key solves directly, the second with the same key builds the
    operator, later ones apply it (:class:`adaptkin.estimation.laws.ImplicitUpdate`).
    """
    p = phi.shape[0]
    m = e.shape[0]
    for a in range(p):
        s = 0.0
        for r in range(m):
            s += W[r, a] * e[r]
        wte[a] = s
    same = ui[0] == version and abs(uf[0] - h) <= 1e-9 * h
    if same and ui[1] == 1:
        for a in range(p):
            s = cu[a]
            for c in range(p):
                s += A[a, c] * phi[c] - G[a, c] * wte[c]
            out[a] = s
        return
    hk = h * learning_gain
    if not same:
        ui[0], ui[1], uf[0] = version, 0, h
        # (I + h k Gamma S) phi+ = r  <=>  (Gamma^-1 + h k S) phi+ = Gamma^-1 r, symmetric
        # positive definite for a positive semi-definite S: Cholesky, half the work of LU
        spd = _v2_from(lu_work, p)  # LU scratch, free until the fallback below
        for a in range(p):
            for c in range(p):
                spd[a, c] = hk * S[a, c]
            spd[a, a] += 1.0 / gamma[a]
            rhs[a] = phi[a] / gamma[a] + h * (learning_gain * b[a] - wte[a])
        if cholesky(spd, lhs):
            cholesky_solve(lhs, rhs, out)
            return
        for a in range(p):  # pragma: no cover - S not positive semi-definite (rounding)
            g = hk * gamma[a]
            for c in range(p):
                lhs[a, c] = g * S[a, c]
            lhs[a, a] += 1.0
            rhs[a] = phi[a] + h * (learning_gain * gamma[a] * b[a] - gamma[a] * wte[a])
        lu_solve(lhs, rhs, _v2_from(lu_work, p), pivots, out)
        return
    for a in range(p):
        g = hk * gamma[a]
        for c in range(p):
            lhs[a, c] = g * S[a, c]
        lhs[a, a] += 1.0
    lu_inverse(lhs, _v2_from(lu_work, p), pivots, column, A)
    for a in range(p):
        s = 0.0
        for c in range(p):
            s += A[a, c] * (hk * gamma[c] * b[c])
            G[a, c] = A[a, c] * (h * gamma[c])
        cu[a] = s
    ui[1] = 1
    for a in range(p):
        s = cu[a]
        for c in range(p):
            s += A[a, c] * phi[c] - G[a, c] * wte[c]
        out[a] = s


@njit(cache=True)
def damped_command(
    Jhat: np.ndarray,
    rhs: np.ndarray,
    threshold: float,
    max_damping: float,
    LU: np.ndarray,
    pivots: np.ndarray,
    svd_work: np.ndarray,
    mm: np.ndarray,
    mm2: np.ndarray,
    y: np.ndarray,
    tau: np.ndarray,
) -> float:
    """``Jhat tau = rhs``, damped below ``sigma_min = threshold`` (as
    :func:`adaptkin.estimation.laws.damped_solve`).

    ``sigma_min >= 1 / ||Jhat^-1||_F`` (:func:`~adaptkin._kernels.linalg.inverse_frobenius2`,
    from the LU factors the solve needs anyway) certifies most steps as undamped; only when the
    bound does not is ``sigma_min`` computed (Jacobi). Returns ``sigma_min``, or NaN when it was
    not needed (certified ``>= threshold``).
    """
    m = Jhat.shape[0]
    factored = lu_factor(Jhat, LU, pivots)
    if factored and inverse_frobenius2(LU, pivots, y) * threshold * threshold <= 1.0:
        lu_apply(LU, pivots, rhs, tau)
        return math.nan
    sigma = smallest_singular_value(Jhat, svd_work)
    if sigma >= threshold:  # (an exactly singular Jhat has sigma ~ 0: here only if threshold ~ 0)
        lu_apply(LU, pivots, rhs, tau)
        return sigma
    damping2 = (1.0 - (sigma / threshold) ** 2) * max_damping * max_damping
    for a in range(m):
        for c in range(m):
            s = 0.0
            for k in range(Jhat.shape[1]):
                s += Jhat[a, k] * Jhat[c, k]
            mm[a, c] = s
        mm[a, a] += damping2
    if cholesky(mm, mm2):
        cholesky_solve(mm2, rhs, y)
    else:  # pragma: no cover - J J^T + lambda^2 I is positive definite unless NaN
        lu_solve(mm, rhs, LU, pivots, y)
    for k in range(Jhat.shape[1]):
        s = 0.0
        for a in range(m):
            s += Jhat[a, k] * y[a]
        tau[k] = s
    return sigma


@njit(cache=True)
def _finite(a: np.ndarray) -> bool:
    for k in range(a.shape[0]):
        if not math.isfinite(a[k]):
            return False
    return True


#: The one signature :func:`controller_step` is compiled for: the buffers contiguous, every
#: input array of any layout (so that no caller's array layout triggers another compilation).
STEP_SIGNATURE = types.int64(
    types.float64[::1],
    types.int64[::1],
    types.float64[:, ::1],
    types.float64,
    types.float64[:],
    types.float64[:, :],
    types.float64[:, :],
    types.float64[:, :],
    types.float64[:],
    types.float64[:],
    types.float64[:],
    types.float64[:, :],
    types.float64[:, :],
)


@njit(STEP_SIGNATURE, cache=True)
def controller_step(  # noqa: C901 - one fused step, in the order of the controller's docs
    f: np.ndarray,
    i: np.ndarray,
    ring: np.ndarray,
    t: float,
    q: np.ndarray,
    J6: np.ndarray,
    K: np.ndarray,
    H: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    xd_dot: np.ndarray,
    R: np.ndarray,
    R_d: np.ndarray,
) -> int:
    """One step of :meth:`adaptkin.control.controller.AdaptiveController.step` (see there); ``tau``
    is
    left in the ``tau`` block. Returns a status code (module docstring)."""
    iscal = _iv(i, _I_ISCAL, N_ISCAL)
    m, p, n = iscal[IS_M], iscal[IS_P], iscal[IS_N]
    scal = _v1(f, i, _F_SCAL, N_SCAL)
    # ---- validation: nothing changes before every check has passed
    if iscal[IS_HAS_T] == 1 and not t > scal[SC_LAST_T]:
        return ERR_TIME
    if not _finite(q):
        return ERR_Q
    missing = False
    for r in range(m):
        if math.isinf(x[r]):
            return ERR_X_INFINITE
        if math.isnan(x[r]):
            missing = True
    if not _finite(xd):
        return ERR_XD
    if not _finite(xd_dot):
        return ERR_XD_DOT
    n_ori = i[_I_ORI_AXES] - i[_I_ORI_ROWS]
    pos_rows = _iv(i, _I_POS_ROWS, m - n_ori)  # rows on which Y, W, B, X can be non-zero
    ori_rows = _iv(i, _I_ORI_ROWS, n_ori)
    if n_ori > 0:
        for a in range(3):
            for c in range(3):
                if not (math.isfinite(R[a, c]) and math.isfinite(R_d[a, c])):
                    return ERR_ROTATION
    wi = _iv(i, _I_WI, 2)
    prof = _v1(f, i, _F_PROF, N_PROF)
    t_start = cycles()
    # ---- regressor at q
    x_nom = _v1(f, i, _F_XNOM, m)
    Y = _v2(f, i, _F_Y, m, p)
    c_vec = _v1(f, i, _F_C, m)
    J = _v2(f, i, _F_J, m, n)
    B = _v3(f, i, _F_B, m, p, n)
    phi0 = _v1(f, i, _F_PHI0, p)
    regressor_eval(
        J6,
        K,
        H,
        _iv(i, _I_KCOL, p),
        _v2(f, i, _F_U, p, 3),
        _v2(f, i, _F_MOVES, p, n),
        _iv(i, _I_ROWS, m),
        _iv(i, _I_VCOLS, n),
        phi0,
        x_nom,
        Y,
        c_vec,
        J,
        B,
    )
    phi = _v1(f, i, _F_PHI, p)
    e = _v1(f, i, _F_WE, m)
    t_regressor = cycles()
    prof[PR_REGRESSOR] += t_regressor - t_start
    # ---- orientation error e_R = log3(R_d R^T) on the orientation rows
    rot = _v1(f, i, _F_WROT, 3)
    if n_ori > 0:
        M = _v2(f, i, _F_WR, 3, 3)
        for a in range(3):
            for b_ in range(3):
                s = 0.0
                for k in range(3):
                    s += R_d[a, k] * R[b_, k]
                M[a, b_] = s
        log3(M, rot)
    ori_axes = _iv(i, _I_ORI_AXES, n_ori)
    t_oriented = cycles()
    prof[PR_COMMAND] += t_oriented - t_regressor  # the error, part of law (6)
    t_update = t_oriented  # (no stack or update on a missing sample)
    # ---- stack and update law (measured samples only)
    last_e = _v1(f, i, _F_LAST_E, m)
    last_W = _v2(f, i, _F_LAST_W, m, p)
    si = _iv(i, _I_SI, 2)
    S = _v2(f, i, _F_S, p, p)
    bvec = _v1(f, i, _F_BV, p)
    info_sum = iscal[IS_INFO_SUM] == 1
    N = (i[_F_ST_X] - i[_F_ST_W]) // (m * p)  # stack capacity (0 for the information sum)
    if missing:
        for r in range(m):
            s = c_vec[r]
            for k in range(p):
                s += Y[r, k] * phi[k]
            e[r] = xd[r] - s  # x_hat = Y phihat + c
    else:
        xv = _v1(f, i, _F_WX, m)
        for r in range(m):
            xv[r] = x[r]
        for k in range(n_ori):
            xv[ori_rows[k]] = 0.0  # Y and c are zero there: no information on phi
        # window (12)-(13): push x - c and Y
        x_net = _v1(f, i, _F_WRHS, m)
        for r in range(m):
            x_net[r] = xv[r] - c_vec[r]
        wf = _v1(f, i, _F_WF, 1)
        status = window_push(
            ring, wi, wf, t, x_net, Y, scal[SC_WINDOW], scal[SC_RECORD], scal[SC_MAXRATIO]
        )
        if status == GROW:  # nothing but scratch has changed so far: grow the ring, call again
            return NEED_GROW
        st_W = _v3(f, i, _F_ST_W, N, m, p)
        st_X = _v2(f, i, _F_ST_X, N, m)
        st_t = _v1(f, i, _F_ST_T, N)
        st_gram = _v3(f, i, _F_ST_GRAM, N, p, p)
        st_mom = _v2(f, i, _F_ST_MOM, N, p)
        v = _v1(f, i, _F_V, p)
        wv2 = _v1(f, i, _F_WV2, N)
        sf = _v1(f, i, _F_SF, 2)
        w_stack = _v1(f, i, _F_WSTACK, 3 * p * p + 3 * N + 8)
        minexc2 = scal[SC_MINEXC2]
        pend_x = _v1(f, i, _F_PEND_X, m)
        pend_Y = _v2(f, i, _F_PEND_Y, m, p)
        if iscal[IS_PENDING] == 1:  # the absolute point kept from the last window, first
            iscal[IS_PENDING] = 0
            iscal[IS_OFFERS] += 1
            if info_sum:
                sum_consider(S, bvec, si, pend_Y, pend_x, minexc2, pos_rows)
            else:
                stack_consider(
                    st_W, st_X, st_t, st_gram, st_mom, S, bvec, v, wv2, sf, si,
                    pend_Y, pend_x, scal[SC_PEND_T], minexc2, w_stack, pos_rows,
                )  # fmt: skip
        if status == DUE:
            capacity = ring.shape[0]
            start = wi[0]
            end = (start + wi[1] - 1) % capacity
            Wwin = _v2(f, i, _F_WWWIN, m, p)
            Xwin = _v1(f, i, _F_WXWIN, m)
            k = 1 + m
            for r in range(m):
                Xwin[r] = ring[end, 1 + r] - ring[start, 1 + r]
                for col in range(p):
                    Wwin[r, col] = ring[end, k] - ring[start, k]
                    k += 1
            accepted = True
            if iscal[IS_GATE_ON] == 1:
                res2 = 0.0
                for r in range(m):
                    s = Xwin[r]
                    for col in range(p):
                        s -= Wwin[r, col] * phi[col]
                    res2 += s * s
                accepted = gate_accept(
                    _v1(f, i, _F_GATE_R, i[_F_SCAL] - i[_F_GATE_R]),
                    _iv(i, _I_GI, 4),
                    scal[SC_GATE_RATIO],
                    iscal[IS_GATE_WARMUP],
                    scal[SC_GATE_FLOOR],
                    math.sqrt(res2),
                )
            if accepted:
                iscal[IS_OFFERS] += 1
                if info_sum:
                    sum_consider(S, bvec, si, Wwin, Xwin, minexc2, pos_rows)
                else:
                    stack_consider(
                        st_W, st_X, st_t, st_gram, st_mom, S, bvec, v, wv2, sf, si,
                        Wwin, Xwin, t, minexc2, w_stack, pos_rows,
                    )  # fmt: skip
                if iscal[IS_ABSOLUTE] == 1:
                    # the window's end sample, offered at the next sample so that no step pays
                    # two stack offers
                    k = 1 + m
                    for r in range(m):
                        pend_x[r] = ring[end, 1 + r]
                        for col in range(p):
                            pend_Y[r, col] = ring[end, k]
                            k += 1
                    scal[SC_PEND_T] = ring[end, 0]
                    iscal[IS_PENDING] = 1
        t_stack = cycles()
        prof[PR_STACK] += t_stack - t_oriented
        if iscal[IS_HAS_UPDATE] == 1:
            out = _v1(f, i, _F_WP, p)
            implicit_update(
                _v2(f, i, _F_A, p, p), _v1(f, i, _F_CU, p), _v2(f, i, _F_G, p, p),
                _v1(f, i, _F_UF, 1), _iv(i, _I_UI, 2), _v1(f, i, _F_GAMMA, p), scal[SC_KCL],
                phi, t - scal[SC_LAST_UPDATE_T], last_W, last_e, S, bvec, si[1],
                _v2(f, i, _F_WLHS, p, p), _v2(f, i, _F_WLU, max(m, p), max(m, p)),
                _iv(i, _I_WPIV, p), _v1(f, i, _F_WCOL, p), _v1(f, i, _F_WP2, p),
                _v1(f, i, _F_WP3, p),
                out,
            )  # fmt: skip
            lower = _v1(f, i, _F_LOWER, p)
            upper = _v1(f, i, _F_UPPER, p)
            for k in range(p):  # projection onto the bounds (footnote 3)
                phi[k] = min(max(out[k], lower[k]), upper[k])
        t_update = cycles()
        prof[PR_UPDATE] += t_update - t_stack
        for r in range(m):
            e[r] = xd[r] - xv[r]
    for k in range(n_ori):
        e[ori_rows[k]] = rot[ori_axes[k]]
    # ---- control law (6)
    Jhat = _v2(f, i, _F_WJHAT, m, n)
    for r in range(m):
        for j in range(n):
            Jhat[r, j] = J[r, j]
    for r in pos_rows:  # B is zero on the orientation rows
        for j in range(n):
            s = J[r, j]
            for k in range(p):
                s += (phi[k] - phi0[k]) * B[r, k, j]
            Jhat[r, j] = s
    rhs = _v1(f, i, _F_WRHS, m)
    ke = _v1(f, i, _F_KE, m)
    for r in range(m):
        rhs[r] = xd_dot[r] + ke[r] * e[r]
    tau = _v1(f, i, _F_TAU, n)
    sigma = damped_command(
        Jhat, rhs, scal[SC_THRESH], scal[SC_MAXDAMP], _v2(f, i, _F_WSVD, m, m),
        _iv(i, _I_WPIV, m), _v2(f, i, _F_WMM2, m, m),  # (Jacobi scratch, dead before mm2)
        _v2(f, i, _F_WMM, m, m), _v2(f, i, _F_WMM2, m, m), _v1(f, i, _F_WY, m), tau,
    )  # fmt: skip
    scal[SC_SIGMA] = sigma
    iscal[IS_SIGMA_KNOWN] = 0 if math.isnan(sigma) else 1
    iscal[IS_CLIPPED] = 0
    if iscal[IS_HAS_VMAX] == 1:
        vmax = _v1(f, i, _F_VMAX, n)
        for j in range(n):
            clipped = min(max(tau[j], -vmax[j]), vmax[j])
            if clipped != tau[j]:
                iscal[IS_CLIPPED] = 1
            tau[j] = clipped
    t_command = cycles()
    prof[PR_COMMAND] += t_command - t_update
    # ---- bookkeeping: the error and regressor of this step drive the next update
    scal[SC_LAST_T] = t
    iscal[IS_HAS_T] = 1
    if missing:
        for r in range(m):
            last_e[r] = 0.0
            for k in range(p):
                last_W[r, k] = 0.0
        iscal[IS_MISSING] += 1
        prof[PR_TOTAL] += cycles() - t_start
        return OK_MISSING
    error = _v1(f, i, _F_ERROR, m)
    for r in range(m):
        last_e[r] = e[r]
        error[r] = e[r]
        for k in range(p):
            last_W[r, k] = 0.0
    for r in pos_rows:
        for k in range(p):
            s = 0.0
            for j in range(n):
                s += B[r, k, j] * tau[j]
            last_W[r, k] = s  # W(q, tau) = B tau (zero on the orientation rows)
    scal[SC_LAST_UPDATE_T] = t
    iscal[IS_HAS_UPDATE] = 1
    prof[PR_TOTAL] += cycles() - t_start
    return OK
