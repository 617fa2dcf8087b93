r"""Parameters of the full geometric model, selected by name and glob.

Names, kinds, frames and units (every value is a *change* from the nominal URDF, zero there):

* ``<joint>.x|y|z`` (translation) [m]: the joint origin's translation ``t`` becomes ``t + d``,
  ``d`` in the parent link frame (the URDF ``<origin xyz>``);
* ``<joint>.rx|ry|rz`` (rotation) [rad]: the origin's rotation ``R`` becomes ``R Exp(w)``, ``w``
  the rotation vector in the joint frame (a local perturbation: no rpy singularity, identity at
  zero);
* ``<joint>.offset`` (offset) [rad or m]: the zero offset of a revolute, continuous or prismatic
  joint, ``q_true = q_measured + offset``; folded into the origin as ``O Exp(offset a)``
  (rotation about the joint axis ``a``) or ``O Trans(offset a)``;
* ``base.x|y|z|rx|ry|rz`` (base) [m, rad]: the pose ``T_b = (R_b, t_b)`` of the URDF root in
  the measurement (tracker) frame, ``t_b = t_b0 + d``, ``R_b = R_b0 Exp(w)``;
* ``marker.x|y|z`` (marker) [m]: the measured point in the task frame, ``m = m_0 + d``;
* ``<joint>.compliance`` (compliance) [rad/Nm]: the deflection of a revolute joint under
  gravity, ``q_true = q_measured + offset + c tau_g(q_measured)``, ``tau_g`` the generalised
  gravity torque of the joint [Nm] (Pinocchio's ``computeGeneralizedGravity`` with the URDF's
  inertias at the nominal geometry, gravity 9.81 m/s^2 along the URDF root's -z); for a joint
  whose link lags behind the motor under load, ``c = -1/k`` (``k`` its stiffness [Nm/rad]).
  Not a URDF quantity: the calibrated URDF does not carry it (``frames.json`` does). Only a
  pattern ending in ``.compliance`` selects it (``arm_3_joint.*`` does not), and no preset
  includes it (``compliance=True`` of :func:`preset_names` adds it).

The measured point is ``x = R_b (oMf(q) m) + t_b`` in the measurement frame; with orientation
axes, ``R = R_b R_f(q)``. Only joints on the chain from the root to the task frame move it, so
only they have parameters.

Presets (:func:`preset_names`): ``translations`` (every origin translation on the chain, the
translation-only model), ``offsets`` (plus every joint's zero offset), ``full`` (plus every
origin rotation); ``base=True``, ``marker=True`` and ``compliance=True`` add those kinds.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, ParameterNotFound
from adaptkin.model.robot import Robot

__all__ = [
    "KINDS",
    "MODELS",
    "ChainJoint",
    "GeometryParameter",
    "ParameterVector",
    "available_parameters",
    "chain_joints",
    "preset_names",
    "select_parameters",
]

#: Parameter kinds, in the order of the vector.
KINDS = ("translation", "rotation", "offset", "base", "marker", "compliance")
#: Model presets.
MODELS = ("translations", "offsets", "full")
_AXES = ("x", "y", "z")
_ROTATIONS = ("rx", "ry", "rz")


@dataclass(frozen=True)
class ChainJoint:
    """A URDF joint on the chain from the root to the task frame.

    Attributes:
        name: URDF joint name.
        frame_id: Its Pinocchio frame (type ``JOINT`` or ``FIXED_JOINT``).
        moving: Whether it is a moving joint.
        joint_id: Pinocchio joint index (moving joints; 0 for fixed ones).
        kind: ``"revolute"``, ``"prismatic"`` or ``"fixed"`` (continuous joints are revolute).
    """

    name: str
    frame_id: int
    moving: bool
    joint_id: int
    kind: str


@dataclass(frozen=True)
class GeometryParameter:
    """One parameter of the full model (module docstring).

    Attributes:
        name: ``"<joint>.<x|y|z|rx|ry|rz|offset>"``, ``"base.<...>"`` or ``"marker.<x|y|z>"``.
        kind: One of :data:`KINDS`.
        owner: The URDF joint name, ``"base"`` or ``"marker"``.
        axis: 0-2 for x, y, z (translation, marker, base translation), 3-5 for rx, ry, rz
            (rotation, base rotation), 6 for an offset, 7 for a compliance.
        unit: ``"m"``, ``"rad"`` or ``"rad/Nm"`` (compliance).
    """

    name: str
    kind: str
    owner: str
    axis: int
    unit: str


class ParameterVector:
    """What a model holding a ``parameters`` list (and their ``names``) offers about its
    parameter vector: its size, units and the check of a vector (the full model and its
    several-session form share it)."""

    parameters: list[GeometryParameter]
    names: list[str]

    @property
    def size(self) -> int:
        """Number of parameters p."""
        return len(self.parameters)

    def units(self) -> list[str]:
        """Unit of each parameter, ``"m"``, ``"rad"`` or ``"rad/Nm"``."""
        return [p.unit for p in self.parameters]

    def check(self, theta: object, argument: str = "theta") -> np.ndarray:
        """``theta`` as a finite (p,) array, or :class:`InvalidArgument`."""
        array = np.asarray(theta, dtype=float)
        if array.shape != (self.size,) or not np.all(np.isfinite(array)):
            raise InvalidArgument(
                argument, f"expected {self.size} finite values ({', '.join(self.names)})"
            )
        return array


def _joint_kind(model: pin.Model, frame: pin.Frame) -> str:
    if frame.type != pin.FrameType.JOINT:
        return "fixed"
    jid = int(frame.parentJoint)
    if model.joints[jid].shortname() == "JointModelMimic":  # the master's type
        jid = int(dict(zip(model.mimicking_joints, model.mimicked_joints, strict=True))[jid])
    shortname = model.joints[jid].shortname()
    return "prismatic" if "P" in shortname.replace("JointModel", "")[:2] else "revolute"


def chain_joints(robot: Robot, frame: str) -> list[ChainJoint]:
    """The URDF joints from the root to ``frame``, root first."""
    model = robot.model
    fid = robot.frame_id(frame)
    chain: list[ChainJoint] = []
    current = fid
    while current != 0:
        f = model.frames[current]
        if f.type in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT) and f.name != "universe":
            moving = f.type == pin.FrameType.JOINT
            chain.append(
                ChainJoint(
                    f.name, current, moving, int(f.parentJoint) if moving else 0,
                    _joint_kind(model, f),
                )
            )  # fmt: skip
        parent = int(f.parentFrame)
        if parent == current:
            break
        current = parent
    return chain[::-1]


def available_parameters(robot: Robot, frame: str) -> list[GeometryParameter]:
    """Every parameter that moves the measured point of a task on ``frame``, in vector order:
    translations, rotations and offsets per chain joint (root first), then base, then marker,
    then the revolute joints' compliances (root first)."""
    out: list[GeometryParameter] = []
    for joint in chain_joints(robot, frame):
        out += [GeometryParameter(f"{joint.name}.{a}", "translation", joint.name, k, "m")
                for k, a in enumerate(_AXES)]  # fmt: skip
        out += [GeometryParameter(f"{joint.name}.{a}", "rotation", joint.name, 3 + k, "rad")
                for k, a in enumerate(_ROTATIONS)]  # fmt: skip
        if joint.moving:
            unit = "m" if joint.kind == "prismatic" else "rad"
            out.append(GeometryParameter(f"{joint.name}.offset", "offset", joint.name, 6, unit))
    out += [GeometryParameter(f"base.{a}", "base", "base", k, "m") for k, a in enumerate(_AXES)]
    out += [GeometryParameter(f"base.{a}", "base", "base", 3 + k, "rad")
            for k, a in enumerate(_ROTATIONS)]  # fmt: skip
    out += [GeometryParameter(f"marker.{a}", "marker", "marker", k, "m")
            for k, a in enumerate(_AXES)]  # fmt: skip
    out += [GeometryParameter(f"{joint.name}.compliance", "compliance", joint.name, 7, "rad/Nm")
            for joint in chain_joints(robot, frame)
            if joint.moving and joint.kind == "revolute"]  # fmt: skip
    return out


def preset_names(
    robot: Robot,
    frame: str,
    model: str = "translations",
    base: bool = False,
    marker: bool = False,
    compliance: bool = False,
) -> list[str]:
    """Parameter names of a preset (module docstring); ``compliance`` adds every revolute
    chain joint's gravity compliance.

    Raises:
        InvalidArgument: ``model`` is not one of :data:`MODELS`.
    """
    if model not in MODELS:
        raise InvalidArgument("model", f"unknown model {model!r}; valid: {', '.join(MODELS)}")
    kinds = {"translations": {"translation"}, "offsets": {"translation", "offset"}}.get(
        model, {"translation", "rotation", "offset"}
    )
    if base:
        kinds.add("base")
    if marker:
        kinds.add("marker")
    if compliance:
        kinds.add("compliance")
    return [p.name for p in available_parameters(robot, frame) if p.kind in kinds]


def select_parameters(
    robot: Robot, frame: str, patterns: str | Iterable[str]
) -> list[GeometryParameter]:
    """The parameters matching ``patterns`` (exact names or globs, comma-separated or a list),
    in vector order; compliances only for patterns ending in ``.compliance``.

    Raises:
        ParameterNotFound: A pattern matches nothing (lists the valid names).
        InvalidArgument: No pattern, or an offset asked of a fixed joint (it has none).
    """
    items: Sequence[str] = patterns.split(",") if isinstance(patterns, str) else list(patterns)
    items = [p.strip() for p in items if p.strip()]
    if not items:
        raise InvalidArgument("patterns", "select at least one parameter")
    available = available_parameters(robot, frame)
    names = [p.name for p in available]
    fixed = {j.name for j in chain_joints(robot, frame) if not j.moving}
    chosen: set[str] = set()
    geometric = [p.name for p in available if p.kind != "compliance"]
    for pattern in items:
        matched = fnmatch.filter(names if pattern.endswith(".compliance") else geometric, pattern)
        if not matched:
            owner = pattern.rsplit(".", 1)[0]
            if pattern.endswith(".offset") and owner in fixed:
                raise InvalidArgument(
                    "patterns",
                    f"{pattern!r}: joint {owner!r} is fixed, it has no zero offset (offsets "
                    "apply to revolute, continuous and prismatic joints)",
                )
            if pattern.endswith(".compliance") and owner in {
                j.name for j in chain_joints(robot, frame)
            }:
                raise InvalidArgument(
                    "patterns",
                    f"{pattern!r}: joint {owner!r} is not revolute, it has no compliance "
                    "(compliances apply to revolute and continuous joints)",
                )  # fmt: skip
            raise ParameterNotFound(pattern, names)
        chosen.update(matched)
    return [p for p in available if p.name in chosen]
