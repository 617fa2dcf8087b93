"""Geometric parameters: translation components of URDF joint origins, selected by name.

A parameter is named ``<urdf joint name>.<x|y|z>``: one component of the ``xyz`` of that joint's
``<origin>``, expressed in the *parent link* frame, in [m], exactly as written in the URDF. Both
moving and fixed joints qualify, so tool offsets (a fixed ``ee_joint``) are parameters too.

Pinocchio merges fixed joints into their parent joint: the placement of a moving joint ``j``
relative to its parent joint ``P`` is ``M_L * O_j`` where ``M_L`` is the placement of ``j``'s
parent link in ``P`` and ``O_j`` the URDF origin. Changing ``O_j.xyz[a]`` by ``d`` therefore moves

* a moving joint: ``jointPlacements[j].translation`` by ``d * u`` with ``u = M_L.rotation[:, a]``;
* a fixed joint ``k``: the placement of every frame below ``k`` that is attached to ``P`` (the
  fixed joint's own frame, its child link, further fixed frames) and of every moving joint whose
  parent link lies below ``k``, all by ``d * u``.

So the map from the parameter vector ``phi`` to the model's placements is affine,
``t_target = t_target_nominal + sum_p (phi_p - phi_nominal_p) u_p``, which is what
:meth:`ParameterSet.apply` writes and what makes the end-effector position exactly linear in
``phi`` (see :mod:`adaptkin.model.regressor`).
"""

from __future__ import annotations

import fnmatch
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidArgument, JointNotFound, ParameterNotFound
from adaptkin.model.robot import Robot

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Target:
    """One placement that a parameter moves.

    Attributes:
        kind: ``"joint"`` (``model.jointPlacements[index]``) or ``"frame"``
            (``model.frames[index].placement``).
        index: Joint or frame index in the Pinocchio model.
    """

    kind: str
    index: int


@dataclass(frozen=True)
class GeometricParameter:
    """One translation component of one URDF joint origin.

    Attributes:
        name: ``"<joint>.<axis>"``.
        joint: URDF joint name.
        axis: 0, 1 or 2 for x, y, z of the origin, in the parent link frame.
        parent_joint: Pinocchio index of the moving joint ``P`` that carries the parent link.
        direction: Unit vector ``u`` in the frame of ``P``: the placement change per metre.
        targets: The placements this parameter moves (all expressed in the frame of ``P``).
        fixed: Whether the URDF joint is fixed.
    """

    name: str
    joint: str
    axis: int
    parent_joint: int
    direction: np.ndarray
    targets: tuple[Target, ...]
    fixed: bool


def _frame_ancestors(model: pin.Model, frame_id: int) -> list[int]:
    """Frame indices from ``frame_id`` up its ``parentFrame`` chain to the root (inclusive)."""
    chain = [frame_id]
    while chain[-1] != 0:
        parent = int(model.frames[chain[-1]].parentFrame)
        if parent == chain[-1]:
            break
        chain.append(parent)
    return chain


def _parameters_of_joint(robot: Robot, frame_id: int) -> list[GeometricParameter]:
    """The three parameters of the URDF joint whose Pinocchio frame is ``frame_id``."""
    model = robot.model
    frame = model.frames[frame_id]
    link = model.frames[int(frame.parentFrame)]  # the URDF parent link (BODY frame)
    if frame.type == pin.FrameType.JOINT:
        joint_id = int(frame.parentJoint)
        parent_joint = int(model.parents[joint_id])
        targets: tuple[Target, ...] = (Target("joint", joint_id),)
        fixed = False
    else:
        parent_joint = int(frame.parentJoint)
        below = []
        for fid, other in enumerate(model.frames):
            if other.type == pin.FrameType.JOINT:
                # a child joint's frame hangs from its parent link, which is attached to P
                jid = int(other.parentJoint)
                if int(model.parents[jid]) == parent_joint and frame_id in _frame_ancestors(
                    model, int(other.parentFrame)
                ):
                    below.append(Target("joint", jid))
            elif int(other.parentJoint) == parent_joint and frame_id in _frame_ancestors(
                model, fid
            ):
                below.append(Target("frame", fid))
        targets = tuple(below)
        fixed = True
    rotation = link.placement.rotation
    return [
        GeometricParameter(
            name=f"{frame.name}.{AXES[axis]}",
            joint=frame.name,
            axis=axis,
            parent_joint=parent_joint,
            direction=rotation[:, axis].copy(),
            targets=targets,
            fixed=fixed,
        )
        for axis in range(3)
    ]


def _read_one(model: pin.Model, parameter: GeometricParameter) -> float:
    """``O.xyz[a] = u . (t_target - t_link)`` for the parameter's own placement and parent link."""
    frame_type = pin.FrameType.FIXED_JOINT if parameter.fixed else pin.FrameType.JOINT
    if not model.existFrame(parameter.joint, frame_type):
        kind = "fixed joint" if parameter.fixed else "moving joint"
        valid = [f.name for f in model.frames if f.type == frame_type and f.name != "universe"]
        raise JointNotFound(
            f"{parameter.joint} (of parameter {parameter.name}, in model {model.name!r})",
            valid,
            kind=kind,
        )
    frame = model.frames[model.getFrameId(parameter.joint, frame_type)]
    link = model.frames[int(frame.parentFrame)]
    if parameter.fixed:
        t = frame.placement.translation
    else:
        t = model.jointPlacements[int(frame.parentJoint)].translation
    return float(parameter.direction @ (t - link.placement.translation))


def moves_frame(model: pin.Model, parameter: GeometricParameter, frame_id: int) -> bool:
    """Whether the parameter moves the frame: it shifts the frame's own placement, or the
    placement of a joint that supports the frame's parent joint."""
    support = {int(j) for j in model.supports[int(model.frames[frame_id].parentJoint)]}
    return any(
        (t.kind == "frame" and t.index == frame_id) or (t.kind == "joint" and t.index in support)
        for t in parameter.targets
    )


def all_parameters(robot: Robot) -> list[GeometricParameter]:
    """Every translation parameter of every URDF joint (moving and fixed), in model order."""
    parameters: list[GeometricParameter] = []
    for fid, frame in enumerate(robot.model.frames):
        if frame.name == "universe":
            continue
        is_joint = frame.type == pin.FrameType.JOINT
        is_fixed = frame.type == pin.FrameType.FIXED_JOINT
        if is_joint or is_fixed:
            parameters.extend(_parameters_of_joint(robot, fid))
    return parameters


class ParameterSet:
    """A selection of geometric parameters of a robot, with their nominal values.

    The selection is fixed at construction; its order is the order of ``phi`` everywhere
    (regressor columns, estimates, ``run.npz``).

    Args:
        robot: The nominal robot. Its placements give the nominal values and the write map.
        patterns: Exact names (``"joint2.x"``) or glob patterns (``"*.x"``,
            ``"panda_joint[2-4].*"``), as a list or as one comma-separated string
            (``"joint1.x,joint2.*"``, as :meth:`adaptkin.model.task.Task.create` takes its axes).
            Each must match at least one parameter. Result order: model order.

    Raises:
        ParameterNotFound: A pattern matches nothing; the error lists the valid names.
        InvalidArgument: No pattern given.
    """

    def __init__(self, robot: Robot, patterns: str | Iterable[str]) -> None:
        if isinstance(patterns, str):  # "a.x,b.*" as Task.create takes "x,y,z"
            patterns = patterns.split(",")
        patterns = [p.strip() for p in patterns if p.strip()]
        if not patterns:
            raise InvalidArgument("patterns", "select at least one parameter")
        candidates = all_parameters(robot)
        names = [p.name for p in candidates]
        chosen: set[str] = set()
        for pattern in patterns:
            matched = fnmatch.filter(names, pattern)
            if not matched:
                raise ParameterNotFound(pattern, names, _full_model_hint(pattern))
            chosen.update(matched)
        self.parameters: tuple[GeometricParameter, ...] = tuple(
            p for p in candidates if p.name in chosen
        )
        self._all_parameters = tuple(candidates)
        self.nominal: np.ndarray = self.read(robot.model)
        self.nominal.setflags(write=False)
        self._targets = self._build_targets(robot.model)

    @classmethod
    def from_parameters(
        cls, robot: Robot, parameters: Sequence[GeometricParameter]
    ) -> ParameterSet:
        """A set made of given parameter objects (e.g. a subset of another set)."""
        return cls(robot, [p.name for p in parameters])

    def __len__(self) -> int:
        return len(self.parameters)

    @property
    def names(self) -> list[str]:
        """Parameter names, in the order of ``phi``."""
        return [p.name for p in self.parameters]

    def index(self, name: str) -> int:
        """Position of a parameter in ``phi``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ParameterNotFound(name, self.names) from None

    # ------------------------------------------------------------------ I/O
    def read(self, model: pin.Model) -> np.ndarray:
        """Read the URDF origin components of the selection from a model, shape (p,) [m].

        ``O.xyz[a] = u . (t_target - t_link)`` for the parameter's primary target and parent link.
        """
        return np.array([_read_one(model, p) for p in self.parameters])

    def check(self, phi: object, argument: str = "phi") -> np.ndarray:
        """Convert to a finite float array of shape (p,), or raise InvalidArgument."""
        array = np.asarray(phi, dtype=float)
        if array.shape != (len(self.parameters),):
            raise InvalidArgument(
                argument,
                f"expected {len(self.parameters)} values ({', '.join(self.names)}), "
                f"got shape {array.shape}",
            )
        if not np.all(np.isfinite(array)):
            raise InvalidArgument(argument, f"non-finite entries: {array}")
        return array

    def _build_targets(self, model: pin.Model) -> list[tuple[Target, np.ndarray, np.ndarray]]:
        """For each placement moved by the selection: (target, nominal t (3,), D (3, p))."""
        table: dict[Target, np.ndarray] = {}
        for k, parameter in enumerate(self.parameters):
            for target in parameter.targets:
                table.setdefault(target, np.zeros((3, len(self.parameters))))[:, k] = (
                    parameter.direction
                )
        result = []
        for target, matrix in table.items():
            if target.kind == "joint":
                t0 = model.jointPlacements[target.index].translation.copy()
            else:
                t0 = model.frames[target.index].placement.translation.copy()
            result.append((target, t0, matrix))
        return result

    def write(self, model: pin.Model, phi: object) -> None:
        """Write ``phi`` into ``model`` in place (a model with the nominal's structure).

        ``t_target = t_target_nominal + D_target (phi - phi_nominal)``.
        """
        delta = self.check(phi) - self.nominal
        for target, t0, matrix in self._targets:
            t = t0 + matrix @ delta
            if target.kind == "joint":
                model.jointPlacements[target.index].translation = t
            else:
                model.frames[target.index].placement.translation = t

    def apply(self, robot: Robot, phi: object) -> Robot:
        """Return a copy of ``robot`` with ``phi`` written into it (the estimated model)."""
        twin = robot.copy()
        self.write(twin.model, phi)
        return twin

    def origins(self, model: pin.Model) -> dict[str, np.ndarray]:
        """URDF ``origin xyz`` [m] of each joint that has a selected parameter, read from ``model``.

        Components that are not selected are read too, so the result is a full xyz per joint
        (what a calibrated URDF writes).
        """
        joints = {p.joint for p in self.parameters}
        result: dict[str, np.ndarray] = {}
        for parameter in self._all_parameters:
            if parameter.joint in joints:
                value = _read_one(model, parameter)
                result.setdefault(parameter.joint, np.zeros(3))[parameter.axis] = value
        return result


def _full_model_hint(pattern: str) -> str:
    """What to say of a name of the full geometric model asked of this translation-only one."""
    owner, _, kind = pattern.rpartition(".")
    flag = {"base": "--base", "marker": "--marker"}.get(owner, "--model offsets|full")
    if owner in ("base", "marker") or kind in ("rx", "ry", "rz", "offset"):
        return (
            "a parameter of the full geometric model (adaptkin.model.geometric_model; on the "
            f"command line add {flag}, which selects that model for --params too); this "
            "translation-only model has <joint>.x|y|z only"
        )
    return ""
