r"""Which directions of the full geometric model the data determine, and which of them to fit.

``J`` (rows, p) is the stacked Jacobian of the measured quantities at the current estimate.

1. **Structural identifiability** (:func:`identifiable_columns`): QR with column pivoting of
   ``J`` with its columns scaled to unit norm; columns whose pivot falls below ``rcond`` times
   the largest are *dependent*: to first order, moving them is the same as moving the
   identified columns they are reported with (``combinations``).
2. **Informative columns** (:func:`informative_columns`), when the parameters have Gaussian
   priors ``theta_j ~ N(theta_0j, sigma_j^2)`` (per kind) and the residual noise per row is
   ``s``: the columns without a prior (base, marker) are identified first (step 1 on them
   alone); the others, with those projected out, are scaled by their prior ``sigma_j`` and
   pivoted again. In pivot order, the ``i``-th column's pivot ``|R_ii|`` is the size of its
   effect beyond what the earlier columns explain, in units of its prior ``sigma``, so that
   ``s / |R_ii|`` is its standard deviation from the data, given the earlier columns, in
   prior units. A column is **fitted** only while ``|R_ii| > s`` -- the data determine it
   better than its prior does. The others are held at the prior mean: the limit of the MAP
   estimate, which shrinks a direction of data information ``lambda`` (prior units) by
   ``lambda / (1 + lambda)``, to 0 when ``lambda < 1``. This is the named-parameter analogue
   of truncating the singular value decomposition of the prior-whitened Jacobian at the noise
   level (a rank-revealing QR's pivots follow the singular values). Noise-free data
   (``s -> 0``) fit every structurally identified direction.

**Trees** (:func:`branch_keys`): on a robot with several branches (a torso with two arms), the
pivoting of step 1 runs class by class in increasing
:func:`adaptkin.model.branches.geometry_branch_keys` (the number of end links off the measured
branch that a parameter moves): the columns of the measured branch's own joints (and the base
and marker) first, each later class projected off the span of the columns already chosen, as
:func:`adaptkin.calibration.identifiability.preferred_pivots` does for the translation model.
A shared parameter (the waist's origin, when the measured arm is one of two) is identified only
when nothing local carries its direction; otherwise it is dependent, and the fit holds it at its
start, so that the calibration leaves the other branches where they were.

Columns are selected by name, so each direction the data determine is represented by exactly
one parameter, and a prior acts once per direction, whatever the number of names that would
represent it (an origin rotation about a revolute joint's own axis and the joint's offset; the
origins of a fixed joint and of its neighbour).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from scipy.linalg import qr

from adaptkin.model.branches import geometry_branch_keys
from adaptkin.model.geometric_model import GeometricModel

__all__ = [
    "branch_keys",
    "condition_number",
    "identifiable_columns",
    "identified_columns",
    "informative_columns",
    "keeping_first",
    "mounting_rotations",
    "pivot_keys",
    "pivot_order",
    "pivoted_columns",
    "preference",
    "relative_combinations",
    "still_joints",
    "tool_rotations",
    "visible",
]

#: A column whose norm is below this times the largest column norm is round-off: the
#: parameter does not move the measured quantities (e.g. the offset of a joint whose axis
#: passes through the measured point), and scaling it to unit norm would make its round-off
#: look like an independent direction.
ROUND_OFF = 1e-9


def visible(norms: np.ndarray) -> np.ndarray:
    """Mask of the columns whose norm (``norms``, (p,)) is not round-off (:data:`ROUND_OFF`
    times the largest)."""
    norms = np.asarray(norms, dtype=float)
    return norms > ROUND_OFF * max(float(norms.max(initial=0.0)), 1e-300)


def pivoted_columns(A: np.ndarray, rcond: float) -> tuple[list[int], np.ndarray]:
    """``(order, pivots)``: column indices of ``A`` in pivot order and the absolute diagonal of
    the QR factor, for the columns whose pivot is above ``rcond`` times the largest (``A``'s
    columns as given: scale them first)."""
    if A.shape[1] == 0 or not np.any(A):
        return [], np.zeros(0)
    Rq, order = qr(A, mode="r", pivoting=True)
    diag = np.abs(np.diag(Rq))
    r = int(np.sum(diag > rcond * diag[0])) if diag.size else 0
    return [int(k) for k in order[:r]], diag[:r]


def preference(geometry: GeometricModel, still: Iterable[str] = ()) -> np.ndarray:
    """Column weights (p,) that break the ties of exact duplicates in the pivoting: the base and
    the marker (1) before joint offsets (0.9995) before origins of moving joints (0.999) before
    origins of fixed joints (0.99) before gravity compliances (0.98); so that of a vertical
    first joint's offset and the base's yaw, the base is identified, of a revolute joint's
    offset and its origin rotation about its own axis, the offset, and of a fixed joint's
    origin and its neighbour's, the moving joint's.
    (The base and the offsets were both weighted 1 until the batch kinematics of
    :mod:`adaptkin.model.chain_passes` changed the last bits of the Jacobian and the rounding
    picked the other of that pair.)

    Joints named in ``still`` (moving in the URDF but not in the data: a locked joint) are
    weighted as fixed joints, their translations (0.99) before their origin rotations and
    offset (0.985): with the joint still, the rigid rest of the chain is seen only as a point
    (or a frame), its rotations' columns are exact combinations of the translations', and a
    rotation carrying a translation's direction makes the fit nonlinear where it need not be
    (Levenberg-Marquardt then drifted to a local minimum 1.3 rad away on an arm built for the
    tests)."""
    still = set(still)
    moving = {j.name for j in geometry.chain if j.moving} - still
    return np.array([
        1.0 if p.kind in ("base", "marker")
        else 0.98 if p.kind == "compliance"
        else (0.99 if p.kind == "translation" else 0.985) if p.owner in still
        else 0.9995 if p.kind == "offset"
        else 0.999 if p.owner in moving
        else 0.99
        for p in geometry.parameters
    ])  # fmt: skip


def still_joints(geometry: GeometricModel, q: np.ndarray, threshold: float = 1e-12) -> list[str]:
    """The chain's moving joints that do not move in the configurations ``q`` (K, nq) (every
    position slot's range at most ``threshold`` [rad or m]; the default 1e-12: exactly still,
    the ``still`` of :func:`preference`; the dependent parameters' hints use a wider one)."""
    q = np.asarray(q, dtype=float)
    model = geometry.robot.model
    out = []
    for joint in geometry.chain:
        if joint.moving:
            jm = model.joints[joint.joint_id]
            if np.ptp(q[:, jm.idx_q : jm.idx_q + jm.nq], axis=0).max(initial=0.0) <= threshold:
                out.append(joint.name)
    return out


def branch_keys(geometry: GeometricModel) -> np.ndarray:
    """Per column, the number of end links off the measured branch it moves (int (p,); all 0
    on a serial chain): :func:`adaptkin.model.branches.geometry_branch_keys`."""
    return geometry_branch_keys(geometry.robot, geometry.parameters, geometry.frame)


def tool_rotations(geometry: GeometricModel) -> list[int]:
    """The columns of the origin rotations of the fixed joints between the chain's last moving
    joint and the task frame, when the model has the marker (``[]`` otherwise).

    With the marker's translations they are the pose of the measured body on the task frame: a
    tracked rigid body's or a camera's axes are turned from the URDF frame that carries it by
    whatever angle it was mounted at (0.51 rad for figaroh-examples' UR10 camera on ``tool0``).
    On a pose log they are a frame, like the base and the marker: pivoted with the frames
    (:func:`pivot_keys`) and given no prior (a prior of a few mrad on a mounting angle of half a
    radian is a wrong model, not a regulariser). On a position log they only move the point,
    which the marker's translations do exactly: dependent, never fitted."""
    if not any(parameter.kind == "marker" for parameter in geometry.parameters):
        return []
    moving = [index for index, joint in enumerate(geometry.chain) if joint.moving]
    below = {joint.name for joint in geometry.chain[(moving[-1] + 1 if moving else 0) :]}
    return [
        k for k, parameter in enumerate(geometry.parameters)
        if parameter.kind == "rotation" and parameter.owner in below
    ]  # fmt: skip


def mounting_rotations(geometry: GeometricModel) -> list[int]:
    """Of :func:`tool_rotations`, those of the fixed joint nearest the task frame: the three
    span every turn of the measured body, so they carry its mounting whole (the registration
    and the first pivot class take only them), and the fixed joints above it keep their URDF
    origins."""
    tool = tool_rotations(geometry)
    nearest = geometry.parameters[tool[-1]].owner if tool else None
    return [k for k in tool if geometry.parameters[k].owner == nearest]


def pivot_keys(geometry: GeometricModel, still: Iterable[str] = ()) -> np.ndarray:
    """The pivot classes (int (p,)) of the batch fit's and the identifiability analysis'
    pivoted QR: the base and the marker first, then the rotations of the tool's fixed joint
    nearest the task frame (:func:`mounting_rotations`, the measured body's axes: calibrating
    on a fixed frame added for a tracked body leaves the tool frame above it as it was), then
    the joints' parameters (the other tool joints' rotations among them) by
    :func:`branch_keys`, and within each branch class the origin rotations and offsets of the
    joints in ``still`` after every other column.

    The base and the marker come first so that they carry every direction they can, and the
    joints only what the frames cannot (FIGAROH drops the joint parameters the frames absorb
    for the same reason). The frames are unknown and have no prior, so the priors on the joint
    kinds act only on the joints' own deviations; and a joint parameter carrying a frame's
    direction makes the fit nonlinear where it need not be: of the marker's translations
    across the last joint's axis and that joint's offset (exactly dependent for a point), the
    analysis could pick one translation and the offset (weights 1 and 0.9995 break exact ties
    only), i.e. the marker in polar coordinates, and on noise-free UR5 postures
    (tests/calibration/test_prior_choice.py) Levenberg-Marquardt then stalled 0.46 mm RMS from
    the exact solution, the offset at -0.22 rad, for 1000 steps.

    With a joint still in the data, the rigid rest of the chain is seen as a point (or a frame)
    and its rotations' columns are combinations of the translations' to first order only
    where the point is measured; ties broken by :func:`preference` do not keep a rotation from
    being chosen for a translation's direction when the columns are merely close (numerically,
    or after the base and marker moved). Carrying that direction, the rotation makes the fit
    nonlinear where it need not be: on the test gantry arm (tests/data/test_odd_gantry.urdf),
    one joint locked, Levenberg-Marquardt drove the locked joint's origin rotation to -0.98
    rad, and held out, with the joint moving, the fit was 1.48 mm off. In a later class they
    are chosen only for what no other column carries (a 6-D pose task's orientation).

    Gravity compliances (``<joint>.compliance``) are in that later class too: the geometry
    carries every direction it can, and a compliance only what no rigid geometry explains (an
    offset that changes with the load)."""
    keys = 2 * np.asarray(branch_keys(geometry), dtype=int) + 2
    still = set(still)
    keys[mounting_rotations(geometry)] = 1
    for k, parameter in enumerate(geometry.parameters):
        if parameter.kind in ("base", "marker"):
            keys[k] = 0
        elif parameter.kind == "compliance" or (
            parameter.owner in still and parameter.kind in ("rotation", "offset")
        ):
            keys[k] += 1
    return keys


def pivot_order(geometry: GeometricModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The batch fit's ``(weights, keys)`` for the pivoted QR of measurements on ``q`` (K, nq):
    :func:`preference` and :func:`pivot_keys` with the joints :func:`still_joints` finds in
    ``q``. What :func:`identifiable_columns` takes wherever a set of columns must be the one
    :func:`adaptkin.calibration.geometric_fit.fit_geometry` would choose."""
    still = still_joints(geometry, q)
    return preference(geometry, still), pivot_keys(geometry, still)


def keeping_first(keys: np.ndarray, first: Sequence[int]) -> np.ndarray:
    """Pivot classes (``keys``, :func:`pivot_keys`) in which the columns ``first`` come before
    every other column, each group in its own class order: a pivoted QR with them keeps the
    columns ``first`` (while they stay independent) and adds the others after them, for an
    analysis redone at another ``theta`` that must extend, not replace, an earlier choice."""
    keys = np.asarray(keys, dtype=int)
    later = ~np.isin(np.arange(keys.size), np.asarray(first, dtype=int))
    return np.where(later, keys + int(keys.max()) + 1, keys)


def _class_pivots(A: np.ndarray, rcond: float, keys: np.ndarray) -> list[int]:
    """Pivoted QR of ``A`` class by class in increasing ``keys``: each class's columns
    projected off the span of those chosen before, kept while their pivot is above ``rcond``
    times the largest pivot of ``A`` (its largest column norm); one class: the plain pivoted
    QR of :func:`pivoted_columns`."""
    if A.shape[1] == 0 or not np.any(A):
        return []
    tolerance = rcond * float(np.max(np.linalg.norm(A, axis=0)))
    chosen: list[int] = []
    Q = np.zeros((A.shape[0], 0))
    for key in np.unique(keys):
        columns = np.flatnonzero(keys == key)
        residual = A[:, columns] - Q @ (Q.T @ A[:, columns])
        if not np.any(residual):
            continue
        Rq, order = qr(residual, mode="r", pivoting=True)
        count = int(np.sum(np.abs(np.diag(Rq)) > tolerance))
        chosen += [int(columns[k]) for k in order[:count]]
        if count:
            Q = np.linalg.qr(A[:, chosen])[0]
    return chosen


def identifiable_columns(
    J: np.ndarray,
    rcond: float,
    weights: np.ndarray | None = None,
    keys: np.ndarray | None = None,
) -> tuple[list[int], list[int], dict[int, dict[int, float]], float]:
    """Pivoted QR of ``J`` (rows, p) with unit-norm columns (times ``weights``, default 1, see
    :func:`preference`), class by class in increasing ``keys`` (int (p,), see
    :func:`branch_keys`; default one class): ``(identified, dependent, combinations,
    condition)``.

    Returns:
        identified: Indices of the identified columns, in pivot order.
        dependent: The other indices, sorted.
        combinations: For each dependent column with a non-zero effect, ``{identified column:
            coefficient}`` (the four largest) of the unit-scaled combination it moves with.
        condition: Condition number of the identified, unit-scaled columns.
    """
    norms = np.linalg.norm(J, axis=0)
    p = J.shape[1]
    identified = identified_columns(J, rcond, weights, keys)
    dependent = sorted(set(range(p)) - set(identified))
    seen = visible(norms)
    combinations = relative_combinations(J, identified, [k for k in dependent if seen[k]])
    if not identified:
        return [], list(range(p)), {}, float("inf")
    return identified, dependent, combinations, condition_number(J[:, identified])


def identified_columns(
    J: np.ndarray, rcond: float, weights: np.ndarray | None = None, keys: np.ndarray | None = None
) -> list[int]:
    """The identified columns of :func:`identifiable_columns`, in pivot order, without the
    combinations and the condition number (a least-squares solve and an SVD of ``J`` it
    would compute)."""
    norms = np.linalg.norm(J, axis=0)
    moving = np.flatnonzero(visible(norms))
    scaled = J[:, moving] / norms[moving]
    weighted = scaled if weights is None else scaled * weights[moving]
    if keys is None or np.unique(keys[moving]).size <= 1:
        order, _ = pivoted_columns(weighted, rcond)
    else:
        order = _class_pivots(weighted, rcond, np.asarray(keys)[moving])
    return [int(moving[i]) for i in order]


def condition_number(J: np.ndarray) -> float:
    """Condition number of ``J``'s columns scaled to unit norm (inf if rank-deficient or
    empty)."""
    norms = np.linalg.norm(J, axis=0)
    if J.shape[1] == 0 or not np.all(visible(norms)):
        return float("inf")
    singular = np.linalg.svd(J / norms, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")


def relative_combinations(
    J: np.ndarray, identified: list[int], dependent: list[int]
) -> dict[int, dict[int, float]]:
    """Least-squares coefficients of each dependent unit-scaled column on the identified ones
    (the four largest above 1e-6; columns that do not move are left out)."""
    norms = np.linalg.norm(J, axis=0)
    seen = visible(norms)
    dependent = [k for k in dependent if seen[k]]
    if not identified or not dependent:
        return {}
    A = J[:, identified] / norms[identified]
    B = J[:, dependent] / norms[dependent]
    coefficients = np.linalg.lstsq(A, B, rcond=None)[0]
    out: dict[int, dict[int, float]] = {}
    for j, column in enumerate(dependent):
        weights = coefficients[:, j]
        out[column] = {
            identified[i]: float(weights[i])
            for i in np.argsort(-np.abs(weights))[:4]
            if abs(weights[i]) > 1e-6
        }
    return out


def informative_columns(
    J: np.ndarray, sigmas: np.ndarray, noise: float, rcond: float
) -> tuple[list[int], dict[int, float]]:
    """The columns to fit under priors (module docstring, step 2).

    Args:
        J: Stacked Jacobian (rows, p) [m per parameter unit].
        sigmas: Prior standard deviation per column (p,); ``inf`` for no prior.
        noise: Residual standard deviation per row ``s`` [m].
        rcond: Structural threshold, as :func:`identifiable_columns`.

    Returns:
        ``(fitted, weak)``: the fitted columns (those without a prior first, then the others in
        pivot order), and for each structurally identified column left out, its standard
        deviation from the data given the fitted ones, in units of its prior sigma (> 1).
    """
    norms = np.linalg.norm(J, axis=0)
    seen = visible(norms)
    free = np.flatnonzero(~np.isfinite(sigmas) & seen)
    priored = np.flatnonzero(np.isfinite(sigmas) & seen)
    order, _ = pivoted_columns(J[:, free] / norms[free], rcond)
    fitted = [int(free[i]) for i in order]
    if priored.size == 0:
        return fitted, {}
    W = J[:, priored] * sigmas[priored]
    if fitted:
        Q, _ = np.linalg.qr(J[:, fitted])
        W = W - Q @ (Q.T @ W)
    Rq, pivot = qr(W, mode="r", pivoting=True)
    weak: dict[int, float] = {}
    for i, diagonal in enumerate(np.abs(np.diag(Rq))):
        column = int(priored[pivot[i]])
        # structurally dependent on the columns before it (the unit-scaled test of step 1)
        if diagonal / (sigmas[column] * norms[column]) <= rcond:
            break
        if diagonal > noise and not weak:
            fitted.append(column)
        else:
            weak[column] = float(noise / diagonal)
    return fitted, weak
