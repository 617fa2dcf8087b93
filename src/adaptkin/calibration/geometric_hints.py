r"""What data would make a dependent direction of the full geometric model identifiable.

A column ``k`` of the stacked Jacobian is *dependent* when it lies in the span of the
identified columns ``I`` (:func:`adaptkin.calibration.geometric_directions.
identifiable_columns`). For each dependent column, :func:`dependent_hints` rebuilds the
Jacobian for other data and tests whether ``k`` then adds a direction to ``I``: whether the
residual of its unit-scaled column after projection on the span of ``I``'s columns exceeds
``rcond``. The counterfactual data, in the order they are reported:

1. **more varied postures**: 200 seeded random configurations of every moving chain joint in
   its limits, in place of the data's;
2. **a joint that does not move in the data** (range below 1 mrad or 1 um) set to random values
   in its limits, one joint at a time (``needs joint X to move``);
3. **the orientation measured** (position-only data): the rows of ``log3`` of the orientation,
   weighted by ``orientation_weight`` [m/rad] (``needs the orientation measured (6-D task)``);
4. **the marker elsewhere**: the measured point moved 0.1 m along one axis of the task frame
   (``needs the marker off the joint axis``), or a second point measured with the first
   (``needs a second marker``);
5. **the base known**: the base parameters taken out of ``I`` (``needs the base pose known``),
   likewise the marker (``needs the marker position known``).

A column no counterfactual separates is a duplicate of the identified combination it moves
with for any measurement of that point (e.g. a revolute joint's offset and its origin rotation
about its own axis, or the origins of a fixed joint and of the joint after it): the hint says
so, and that it can be left out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adaptkin.calibration.geometric_directions import pivoted_columns, still_joints, visible
from adaptkin.model.geometric_model import GeometricModel

__all__ = ["dependent_hints", "stacked_jacobian"]

#: A joint whose range in the data is below this [rad or m] does not move.
STILL = 1e-3
#: Offset of the counterfactual marker from the measured one [m].
MARKER_SHIFT = 0.1


def stacked_jacobian(
    geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, orientation: float | None
) -> np.ndarray:
    """Jacobian (rows, p) of the positions (and weighted orientations) on ``q``."""
    _, _, Y = geometry.linearize(theta).evaluate_many(np.asarray(q, dtype=float))
    rows = (
        Y[:, :3] if orientation is None else np.concatenate([Y[:, :3], orientation * Y[:, 3:]], 1)
    )
    return rows.reshape(-1, geometry.size)


class _Spans:
    """The orthonormal bases of :func:`_adds`, each computed once: ``dependent_hints`` tests
    every dependent column against the same few spans, and the pivoted QR of a ``rows x p``
    matrix is most of its cost."""

    def __init__(self) -> None:
        self._bases: dict[tuple[int, tuple[int, ...]], tuple[np.ndarray, np.ndarray | None]] = {}

    def basis(self, J: np.ndarray, cols: tuple[int, ...], rcond: float) -> np.ndarray | None:
        """``Q`` of the span of ``J``'s unit-scaled columns ``cols`` (None for no column)."""
        key = (id(J), cols)
        if key not in self._bases:
            Q = None
            if cols:
                norms = np.linalg.norm(J[:, list(cols)], axis=0)
                A = J[:, list(cols)] / norms
                order, _ = pivoted_columns(A, rcond)
                Q, _ = np.linalg.qr(A[:, order])
            self._bases[key] = (J, Q)  # J kept alive, so its id stays its own
        return self._bases[key][1]


def _adds(
    J: np.ndarray, basis: Sequence[int], k: int, rcond: float, spans: _Spans | None = None
) -> bool:
    """Whether column ``k`` of ``J`` adds a direction to the span of ``basis``' columns."""
    norms = np.linalg.norm(J, axis=0)
    seen = visible(norms)
    if not seen[k]:
        return False
    cols = tuple(c for c in basis if c != k and seen[c])
    column = J[:, k] / norms[k]
    Q = (spans or _Spans()).basis(J, cols, rcond)
    if Q is not None:
        column = column - Q @ (Q.T @ column)
    return bool(np.linalg.norm(column) > rcond)


def _random_configurations(geometry: GeometricModel, q: np.ndarray, count: int, seed: int,
                           joints: Sequence[int] | None = None) -> np.ndarray:  # fmt: skip
    """``count`` copies of the data's configurations (cycled) with the moving chain joints (or
    ``joints``, Pinocchio indices) drawn in their limits ([-pi, pi] when unbounded)."""
    model = geometry.robot.model
    rng = np.random.default_rng(seed)
    out = np.array([q[k % len(q)] for k in range(count)])
    moving = [j.joint_id for j in geometry.chain if j.moving] if joints is None else joints
    for jid in moving:
        joint = model.joints[jid]
        i = joint.idx_q
        if joint.nq == 2:  # continuous: (cos, sin)
            angle = rng.uniform(-np.pi, np.pi, count)
            out[:, i], out[:, i + 1] = np.cos(angle), np.sin(angle)
        else:
            lower = max(float(model.lowerPositionLimit[i]), -np.pi)
            upper = min(float(model.upperPositionLimit[i]), np.pi)
            out[:, i] = rng.uniform(lower, upper, count) if upper > lower else lower
    return out


def dependent_hints(
    geometry: GeometricModel,
    theta: np.ndarray,
    q: np.ndarray,
    identified: Sequence[int],
    dependent: Sequence[int],
    orientation: float | None = None,
    rcond: float = 1e-6,
    seed: int = 0,
) -> dict[int, str]:
    """For each dependent column, which data would make it identifiable (module docstring).

    Args:
        geometry: The model and its selected parameters.
        theta: The estimate at which the data were analysed (p,).
        q: The data's configurations (K, nq).
        identified, dependent: The columns of :func:`identifiable_columns` on these data.
        orientation: ``w_R`` [m/rad] when the data have orientations, None for positions only.
        rcond: The threshold of :func:`identifiable_columns`.
        seed: Seed of the counterfactual configurations.

    Returns:
        ``{column: hint}`` for every dependent column.
    """
    q = np.asarray(q, dtype=float)
    kinds = [p.kind for p in geometry.parameters]
    base = [k for k in identified if kinds[k] != "base"]
    free_marker = [k for k in identified if kinds[k] != "marker"]
    J = stacked_jacobian(geometry, theta, q, orientation)
    J_random = stacked_jacobian(
        geometry, theta, _random_configurations(geometry, q, 200, seed), orientation
    )
    ids = {joint.name: joint.joint_id for joint in geometry.chain}
    still = [(name, ids[name]) for name in still_joints(geometry, q, STILL)]
    J_joint = {
        name: stacked_jacobian(
            geometry,
            theta,
            _random_configurations(geometry, q, max(len(q), 50), seed, [jid]),
            orientation,
        )  # fmt: skip
        for name, jid in still
    }
    J_pose = None if orientation is not None else stacked_jacobian(geometry, theta, q, 0.1)
    shifted = []
    for axis in range(3):
        marker = geometry.marker.copy()
        marker[axis] += MARKER_SHIFT
        moved = GeometricModel(
            geometry.robot, geometry.frame, geometry.names, geometry.base, marker
        )
        shifted.append(stacked_jacobian(moved, theta, q, orientation))
    spans = _Spans()
    both = [np.vstack([J, Js]) for Js in shifted]
    hints: dict[int, str] = {}
    for k in dependent:
        found: list[str] = []
        if _adds(J_random, identified, k, rcond, spans):
            found.append("needs more varied postures (random ones in the joint limits separate it)")
        for name, Jj in J_joint.items():
            if _adds(Jj, identified, k, rcond, spans):
                found.append(f"needs joint {name} to move (it does not in the data)")
        if J_pose is not None and _adds(J_pose, identified, k, rcond, spans):
            found.append("needs the orientation measured (6-D pose task)")
        pairs = zip("xyz", shifted, strict=True)
        axes = [a for a, Js in pairs if _adds(Js, identified, k, rcond, spans)]
        if axes:
            found.append(
                f"needs the marker off the joint axis (e.g. {MARKER_SHIFT} m along "
                f"{'/'.join(axes)} of {geometry.frame})"
            )
        elif any(_adds(Jb, identified, k, rcond, spans) for Jb in both):
            found.append("needs a second marker point measured with the first")
        if kinds[k] != "base" and len(base) < len(identified) and _adds(J, base, k, rcond, spans):
            found.append("needs the base pose known (not estimated)")
        if (kinds[k] != "marker" and len(free_marker) < len(identified)
                and _adds(J, free_marker, k, rcond, spans)):  # fmt: skip
            found.append("needs the marker position known (not estimated)")
        if not found and not np.any(J[:, k]):
            found.append("none: it does not move this point (leave it out)")
        elif not found:
            found.append(
                "none: for any measurement of this point it duplicates what it moves with "
                "(leave it out)"
            )
        hints[int(k)] = "; or ".join(found)
    return hints
