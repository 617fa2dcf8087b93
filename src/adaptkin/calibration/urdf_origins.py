"""The values of URDF joint origins: validated, formatted as URDF text, parsed, composed.

Conventions (those of the URDF):

* A joint ``<origin xyz rpy>`` is the pose of the joint frame in its parent link frame: the
  homogeneous transform ``O = [R, xyz; 0, 1]`` mapping joint-frame coordinates to parent-link
  coordinates, with ``xyz`` in [m] and ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` for
  ``rpy = (roll, pitch, yaw)`` in [rad] (fixed axes x, then y, then z). The child link frame at
  configuration ``q`` is ``O @ Rot(axis, q)`` (revolute, continuous) or ``O @ Trans(q * axis)``
  (prismatic), the axis being expressed in the joint frame.
* A new origin is given as ``xyz`` (3 floats, [m]; the source's ``rpy`` is kept), as a pair
  ``(xyz, rpy)`` ([m], [rad]), or as a 4x4 rigid transform or ``pinocchio.SE3`` (parent link
  frame -> joint frame), rigid to :data:`RIGID_TOLERANCE`.
* A rotation given as a matrix is written as ``rpy = pinocchio.rpy.matrixToRpy(R)``, which
  rebuilds ``R`` to round-off, gimbal lock (pitch = +-pi/2) included.
* Numbers are written with ``repr`` precision (:func:`format_vector`): reading the file back gives
  the same floats. A missing attribute reads as zeros (:func:`parse_vector`), as in URDF.

Nothing here reads or writes a file; :mod:`adaptkin.calibration.urdf_splice` puts the text of an
origin (:class:`OriginText`) into a URDF.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, URDFError

__all__ = [
    "RIGID_TOLERANCE",
    "OriginText",
    "finite_vector",
    "fold_joint_offset",
    "format_vector",
    "origin_matrix",
    "origin_text",
    "parse_vector",
]

RIGID_TOLERANCE = 1e-9
"""Largest deviation of a 4x4 from a rigid transform that is accepted (R^T R, det R, last row)."""

_EXPECTED_ORIGIN = (
    "expected xyz (3 floats, [m]), a pair (xyz, rpy) ([m], [rad]) or a 4x4 rigid transform"
)


@dataclass(frozen=True)
class OriginText:
    """URDF text of a new origin; ``rpy`` None keeps the source's rotation."""

    xyz: str
    rpy: str | None


def origin_text(value: Any, argument: str) -> OriginText:
    """URDF text of one new origin: xyz, (xyz, rpy) or a 4x4 rigid transform (or SE3).

    Args:
        value: The origin, in one of the forms of the module docstring.
        argument: Name of the argument, for the error messages (e.g. ``"origins['joint1']"``).

    Returns:
        Its ``xyz`` and ``rpy`` text (``rpy`` None for an ``xyz`` alone).

    Raises:
        InvalidArgument: ``value`` is none of the forms, is not finite or is not rigid.
    """
    if isinstance(value, pin.SE3):
        value = value.homogeneous
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"{_EXPECTED_ORIGIN}, got {value!r}") from error
    if array.shape == (3,):
        return OriginText(format_vector(finite_vector(array, argument, "[m]")), None)
    if array.shape == (2, 3):
        xyz = finite_vector(array[0], f"{argument} xyz", "[m]")
        rpy = finite_vector(array[1], f"{argument} rpy", "[rad]")
        return OriginText(format_vector(xyz), format_vector(rpy))
    if array.shape == (4, 4):
        matrix = _rigid_transform(array, argument)
        rotation = pin.rpy.matrixToRpy(matrix[:3, :3])
        return OriginText(format_vector(matrix[:3, 3]), format_vector(rotation))
    raise InvalidArgument(argument, f"{_EXPECTED_ORIGIN}, got shape {array.shape}")


def fold_joint_offset(
    origin: npt.ArrayLike, joint_type: str, axis: npt.ArrayLike, offset: float
) -> np.ndarray:
    """Fold a joint zero offset into the joint's origin.

    With ``q_true = q_measured + offset``, the returned origin ``O'`` gives, at the measured
    ``q``, the kinematics of the old origin ``O`` at ``q + offset``:
    ``O' @ Rot(axis, q) == O @ Rot(axis, q + offset)``, i.e. ``O' = O @ Rot(axis, offset)``
    (revolute, continuous), and ``O' = O @ Trans(offset * axis)`` (prismatic).

    Args:
        origin: The joint's origin, a 4x4 rigid transform parent link frame -> joint frame (e.g.
            :func:`origin_matrix` of
            :func:`adaptkin.calibration.urdf_export.read_joint_origins`); a ``pinocchio.SE3`` is
            accepted.
        joint_type: URDF joint type: ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
        axis: The joint's ``<axis xyz>``, in the joint frame; normalised, as urdfdom and Pinocchio
            do (yourdfpy moves a prismatic joint by ``q * axis`` unnormalised: use unit axes).
        offset: The zero offset, [rad] or [m].

    Returns:
        The new origin ``O'``, a 4x4 array.

    Raises:
        InvalidArgument: ``origin`` is not a rigid 4x4, ``joint_type`` is not a moving 1-dof
            type, ``axis`` is not 3 finite floats of nonzero norm, or ``offset`` is not finite.
    """
    matrix = _rigid_transform(origin, "origin")
    direction = finite_vector(axis, "axis", "[-]")
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        raise InvalidArgument("axis", "is the zero vector")
    direction = direction / norm
    try:
        amount = float(offset)
    except (TypeError, ValueError) as error:
        raise InvalidArgument("offset", f"expected a float, got {offset!r}") from error
    if not np.isfinite(amount):
        raise InvalidArgument("offset", f"expected a finite value, got {amount}")
    motion = np.eye(4)
    if joint_type in ("revolute", "continuous"):
        motion[:3, :3] = _axis_rotation(direction, amount)
    elif joint_type == "prismatic":
        motion[:3, 3] = amount * direction
    else:
        raise InvalidArgument(
            "joint_type", f"expected 'revolute', 'continuous' or 'prismatic', got {joint_type!r}"
        )
    return matrix @ motion


def origin_matrix(xyz: npt.ArrayLike, rpy: npt.ArrayLike) -> np.ndarray:
    """The 4x4 transform of a URDF ``<origin xyz rpy>``: ``[Rz(y) Ry(p) Rx(r), xyz; 0, 1]``.

    Args:
        xyz: Translation [m].
        rpy: Roll, pitch, yaw [rad].

    Returns:
        The homogeneous matrix, parent link frame -> joint frame.

    Raises:
        InvalidArgument: ``xyz`` or ``rpy`` is not 3 finite floats.
    """
    matrix = np.eye(4)
    matrix[:3, :3] = pin.rpy.rpyToMatrix(finite_vector(rpy, "rpy", "[rad]"))
    matrix[:3, 3] = finite_vector(xyz, "xyz", "[m]")
    return matrix


def finite_vector(value: Any, argument: str, unit: str) -> np.ndarray:
    """``value`` as 3 finite floats, or InvalidArgument naming ``argument`` and ``unit``."""
    try:
        vector = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"expected 3 floats in {unit}, got {value!r}") from error
    if vector.shape != (3,):
        raise InvalidArgument(argument, f"expected 3 floats in {unit}, got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise InvalidArgument(argument, f"expected finite values, got {vector.tolist()}")
    return vector


def format_vector(vector: np.ndarray) -> str:
    """URDF text of a vector: its floats with ``repr`` precision, separated by spaces."""
    return " ".join(repr(float(v)) for v in vector)


def parse_vector(text: str | None, what: str) -> np.ndarray:
    """An ``xyz`` or ``rpy`` attribute value as 3 floats; zeros if absent (``text`` None).

    Raises:
        URDFError: ``text`` is not 3 numbers; the message starts with ``what``.
    """
    if text is None:
        return np.zeros(3)
    try:
        vector = np.array([float(token) for token in text.split()])
    except ValueError as error:
        raise URDFError(f"{what}: {text!r} is not 3 numbers") from error
    if vector.shape != (3,):
        raise URDFError(f"{what}: {text!r} is not 3 numbers")
    return vector


def _rigid_transform(value: Any, argument: str) -> np.ndarray:
    """``value`` as a finite 4x4 rigid transform (to RIGID_TOLERANCE), or InvalidArgument."""
    if isinstance(value, pin.SE3):
        value = value.homogeneous
    try:
        matrix = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"expected a 4x4 rigid transform, got {value!r}") from error
    if matrix.shape != (4, 4):
        raise InvalidArgument(argument, f"expected a 4x4 rigid transform, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise InvalidArgument(argument, "not a rigid transform: it has non-finite entries")
    rotation = matrix[:3, :3]
    deviation = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if deviation > RIGID_TOLERANCE:
        raise InvalidArgument(
            argument,
            "not a rigid transform: the rotation block is not orthonormal "
            f"(max |R^T R - I| = {deviation:.3g} > {RIGID_TOLERANCE:g})",
        )
    determinant = float(np.linalg.det(rotation))
    if abs(determinant - 1.0) > RIGID_TOLERANCE:
        raise InvalidArgument(
            argument,
            f"not a rigid transform: the rotation block has determinant {determinant:.6g}, "
            "not +1 (a reflection)",
        )
    if float(np.abs(matrix[3] - [0.0, 0.0, 0.0, 1.0]).max()) > RIGID_TOLERANCE:
        raise InvalidArgument(
            argument, f"not a rigid transform: the last row is {matrix[3].tolist()}, not 0 0 0 1"
        )
    return matrix


def _axis_rotation(unit: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``unit`` (Rodrigues)."""
    skew = np.array([[0.0, -unit[2], unit[1]], [unit[2], 0.0, -unit[0]], [-unit[1], unit[0], 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * (skew @ skew)
