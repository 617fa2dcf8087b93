r"""A frame's pose and kinematic regressor at many configurations, without a Pinocchio call per
configuration: :class:`ChainPasses`.

:meth:`adaptkin.model.geometric_model.Linearization.evaluate_many` (the batch fit's residuals
and Jacobians, :mod:`adaptkin.calibration.geometric_fit`) needs, per configuration, the task
frame's pose ``oMf`` and its kinematic regressor (``LOCAL``). For a chain of revolute,
continuous and prismatic joints both follow from forward kinematics along the chain, which
:func:`adaptkin._kernels.chain_passes.chain_passes_batch` runs compiled for a whole block of
configurations (its docstring has the equations). Each chain joint's kind and axis are read
from Pinocchio (:func:`joint_motion`: its transform at probe values), and the result is
checked against Pinocchio's own pass at seeded configurations when the object is built; any
other chain (a mimic, spherical or planar joint, or a check that fails) makes
:attr:`ChainPasses.compiled` False, and :meth:`ChainPasses.passes` then loops over Pinocchio's
pass.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from adaptkin._kernels.chain_passes import chain_passes_batch

__all__ = ["CHUNK", "ChainPasses", "JointMotion", "chain_arrays", "joint_motion"]

#: Configurations evaluated together (bounds the regressors held: 17 MB for the UR5).
CHUNK = 8192

_PROBES = (0.7, -1.9)
#: Largest difference to Pinocchio's pass allowed by the check at construction.
TOLERANCE = 1e-12

#: ``(idx_q, nq, kind, axis, R0, t0)`` of a joint (:func:`joint_motion`).
JointMotion = tuple[int, int, str, np.ndarray, np.ndarray, np.ndarray]

#: ``(iq, nq, kind, parent, axis, R0, t0)`` of a chain (:func:`chain_arrays`).
ChainArrays = tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]

#: A Pinocchio pass: ``q -> (J6, K, H)`` (:meth:`~adaptkin.model.geometric_model.Linearization.
#: pinocchio_pass`).
Pass = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def joint_motion(model: pin.Model, j: int) -> JointMotion | None:
    """``(idx_q, nq, kind, axis, R0, t0)`` of joint ``j`` if it is revolute, continuous or
    prismatic (``kind`` ``"revolute"`` or ``"prismatic"``, ``axis`` in its own frame, ``R0``,
    ``t0`` its placement in its parent), read from its transform at probe values; None for
    another kind."""
    jm = model.joints[j]
    if jm.nq not in (1, 2) or jm.nv != 1 or "Mimic" in jm.shortname():
        return None
    jd = jm.createData()
    q = pin.neutral(model)
    placement = model.jointPlacements[j]
    motions = []
    for value in _PROBES:
        if jm.nq == 1:
            q[jm.idx_q] = value
        else:
            q[jm.idx_q : jm.idx_q + 2] = np.cos(value), np.sin(value)
        jm.calc(jd, q)
        motions.append((jd.M.rotation.copy(), jd.M.translation.copy()))
    R, t = motions[0]
    if np.allclose(R, np.eye(3), atol=1e-12):
        kind, axis = "prismatic", t / _PROBES[0]
    else:
        kind, axis = "revolute", pin.log3(R) / _PROBES[0]
    if abs(np.linalg.norm(axis) - 1.0) > 1e-9:
        return None
    for value, (R_v, t_v) in zip(_PROBES, motions, strict=True):
        R_model = pin.exp3(axis * value) if kind == "revolute" else np.eye(3)
        t_model = axis * value if kind == "prismatic" else np.zeros(3)
        if not (np.allclose(R_v, R_model, atol=1e-12) and np.allclose(t_v, t_model, atol=1e-12)):
            return None
    return (int(jm.idx_q), int(jm.nq), kind, axis, placement.rotation.copy(),
            placement.translation.copy())  # fmt: skip


def chain_arrays(model: pin.Model, chain: list[int], motions: list[JointMotion]) -> ChainArrays:
    """The chain's constants of :func:`adaptkin._kernels.chain_passes.chain_forward`:
    ``(iq, nq, kind, parent, axis, R0, t0)`` of the joints ``chain`` (Pinocchio indices, root
    first) from their :func:`joint_motion` (``kind`` 0 revolute, 1 prismatic; ``parent`` the
    chain position of the parent joint, -1 for the root), the placements ``R0``, ``t0`` read
    from ``model`` (the motions may come from another model with the same joints)."""
    position = {j: k for k, j in enumerate(chain)}
    position[0] = -1
    placements = [model.jointPlacements[j] for j in chain]
    return (
        np.array([m[0] for m in motions], dtype=np.int64),
        np.array([m[1] for m in motions], dtype=np.int64),
        np.array([0 if m[2] == "revolute" else 1 for m in motions], dtype=np.int64),
        np.array([position[int(model.parents[j])] for j in chain], dtype=np.int64),
        np.array([m[3] for m in motions], dtype=float).reshape(-1, 3),
        np.array([p.rotation for p in placements], dtype=float).reshape(-1, 3, 3),
        np.array([p.translation for p in placements], dtype=float).reshape(-1, 3),
    )


class ChainPasses:
    """Poses and kinematic regressors of one frame at many configurations (module docstring).

    Args:
        model: The Pinocchio model.
        frame_id: The frame.
        fallback: Pinocchio's pass ``q -> (J6, K, H)`` on that model and frame, used for the
            check and for chains the kernel does not cover.
        motions: :func:`joint_motion` of the chain joints by Pinocchio index, known from a model
            with the same joints (only the placements are read from ``model``); the others are
            read from ``model``. The check against ``fallback`` runs either way.
    """

    def __init__(
        self,
        model: pin.Model,
        frame_id: int,
        fallback: Pass,
        motions: dict[int, JointMotion | None] | None = None,
    ) -> None:
        self._fallback = fallback
        self._columns = 6 * (model.njoints - 1)
        frame = model.frames[frame_id]
        chain = [int(j) for j in model.supports[int(frame.parentJoint)]][1:]
        known = motions or {}
        found = [known[j] if j in known else joint_motion(model, j) for j in chain]
        self.compiled = all(m is not None for m in found)
        if not self.compiled:
            return
        joints = [m for m in found if m is not None]  # all of them: compiled
        self._maps = (
            np.array(chain, dtype=np.int64),
            *chain_arrays(model, chain, joints),
            frame.placement.rotation.copy(),
            frame.placement.translation.copy(),
        )
        self.compiled = self._agrees(model, joints)

    def _agrees(self, model: pin.Model, joints: list[JointMotion]) -> bool:
        """The kernel equals Pinocchio's pass at three seeded configurations."""
        rng = np.random.default_rng(0)
        q = np.repeat(pin.neutral(model)[None], 3, axis=0)
        for iq, nq, *_ in joints:
            value = rng.uniform(-np.pi, np.pi, size=3)
            if nq == 1:
                q[:, iq] = value
            else:
                q[:, iq], q[:, iq + 1] = np.cos(value), np.sin(value)
        H, K = self._compiled(q)
        for k in range(len(q)):
            _, K_pin, H_pin = self._fallback(q[k])
            if not (np.allclose(H[k], H_pin, rtol=0.0, atol=TOLERANCE)
                    and np.allclose(K[k], K_pin, rtol=0.0, atol=TOLERANCE)):  # fmt: skip
                return False
        return True

    def _compiled(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        H, K = np.empty((len(q), 4, 4)), np.empty((len(q), 6, self._columns))
        chain_passes_batch(np.ascontiguousarray(q, dtype=float), *self._maps, H, K)
        return H, K

    def passes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H (K, 4, 4), K (K, 6, 6 (njoints - 1)))``: the frame's pose in the root and its
        kinematic regressor (``LOCAL``) at the full configurations ``q`` (K, nq)."""
        if self.compiled:
            return self._compiled(q)
        H, K = np.empty((len(q), 4, 4)), np.empty((len(q), 6, self._columns))
        for k in range(len(q)):
            _, K[k], H[k] = self._fallback(q[k])
        return H, K
