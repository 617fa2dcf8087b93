"""Task sub-spaces: which end-effector frame, which task axes, which joints move.

A task is the square (or, for identification from logs, rectangular) block of the frame Jacobian
chosen by the task axes (rows) and the active joints (columns). Every other joint is locked at a
given configuration. Task axes are world-frame position components ``x, y, z`` [m] and, for
orientation, ``rx, ry, rz`` [rad] (rows 3-5 of Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from adaptkin.exceptions import InvalidArgument, InvalidTask, JointNotFound
from adaptkin.model.robot import Robot

#: Valid task axes, in the order of the rows of a 6 x nv Pinocchio Jacobian.
TASK_AXES = ("x", "y", "z", "rx", "ry", "rz")


def parse_axes(axes: str | Iterable[str]) -> tuple[str, ...]:
    """Parse ``"x,y"`` or ``["x", "y"]`` into a tuple of task axes.

    Raises:
        InvalidTask: Unknown or repeated axis, or none given.
    """
    items = axes.split(",") if isinstance(axes, str) else list(axes)
    parsed = tuple(a.strip().lower() for a in items if a.strip())
    if not parsed:
        raise InvalidTask(f"no task axes given; choose from {', '.join(TASK_AXES)}")
    for axis in parsed:
        if axis not in TASK_AXES:
            raise InvalidTask(f"unknown task axis {axis!r}; valid axes: {', '.join(TASK_AXES)}")
    if len(set(parsed)) != len(parsed):
        raise InvalidTask(f"task axes repeat: {','.join(parsed)}")
    return parsed


def parse_names(names: str | Iterable[str]) -> tuple[str, ...]:
    """Parse ``"j1,j2"`` or ``["j1", "j2"]`` into a tuple of names."""
    items = names.split(",") if isinstance(names, str) else list(names)
    return tuple(n.strip() for n in items if n.strip())


@dataclass(frozen=True)
class Task:
    """A validated task: frame x axes x active joints, other joints locked.

    Build with :meth:`Task.create`, which checks every choice against the robot.

    Attributes:
        frame: End-effector frame name.
        frame_id: Its Pinocchio frame index.
        axes: Task axes (subset of :data:`TASK_AXES`), the order of the task vector.
        rows: Row of each axis in a 6 x nv Jacobian (0-2 position, 3-5 orientation).
        joints: Active joint names, the order of ``tau``.
        v_indices: Index of each active joint in Pinocchio's velocity vector.
        q_indices: First index of each active joint in Pinocchio's configuration vector.
        q_sizes: Configuration size of each active joint: 1, or 2 for a continuous joint stored
            as ``(cos, sin)``.
        q_locked: Configuration (nq,) that fixes every joint; active entries are initial values.
    """

    frame: str
    frame_id: int
    axes: tuple[str, ...]
    rows: tuple[int, ...]
    joints: tuple[str, ...]
    v_indices: tuple[int, ...]
    q_indices: tuple[int, ...]
    q_sizes: tuple[int, ...]
    q_locked: np.ndarray

    @classmethod
    def create(
        cls,
        robot: Robot,
        frame: str,
        axes: str | Iterable[str],
        joints: str | Iterable[str],
        q_locked: Sequence[float] | np.ndarray | None = None,
        square: bool = True,
    ) -> Task:
        """Validate and build a task.

        Args:
            robot: The robot the task runs on.
            frame: End-effector frame (a URDF link or fixed-joint name).
            axes: Task axes, e.g. ``"x,y"``.
            joints: Active joints, as many as axes when ``square``.
            q_locked: Configuration (nq,) for the locked joints; default:
                :meth:`~adaptkin.model.robot.Robot.rest` (neutral, within the URDF limits).
            square: Require as many joints as axes (needed by control law (6)).

        Raises:
            FrameNotFound: Unknown frame (lists valid frames).
            JointNotFound: Unknown joint, or a fixed / multi-DoF joint named as active.
            InvalidTask: Non-square task, repeated joint, or a joint that does not move the frame.
        """
        frame_id = robot.frame_id(frame)
        parsed_axes = parse_axes(axes)
        names = parse_names(joints)
        if not names:
            raise InvalidTask(
                f"no active joints given; valid joints: {', '.join(robot.one_dof_joint_names)}"
            )
        if len(set(names)) != len(names):
            raise InvalidTask(f"active joints repeat: {','.join(names)}")
        valid = robot.one_dof_joint_names
        mimic = robot.mimic
        for name in names:
            if name in mimic:
                raise InvalidTask(
                    f"joint {name!r} mimics {mimic[name].master!r} (URDF <mimic>): it follows "
                    f"its master and cannot be an active joint; name {mimic[name].master!r}"
                )
            if name not in valid:
                kind = (
                    "active joint (fixed joints cannot move)"
                    if name in robot.fixed_joint_names
                    else "active joint"
                )
                raise JointNotFound(name, valid, kind=kind)
        if square and len(names) != len(parsed_axes):
            raise InvalidTask(
                f"task is not square: {len(parsed_axes)} axes ({','.join(parsed_axes)}) but "
                f"{len(names)} active joints ({','.join(names)}); control law (6) needs as many "
                "joints as axes"
            )
        model = robot.model
        joint_ids = [robot.joint_id(n) for n in names]
        parent_joint = int(model.frames[frame_id].parentJoint)
        support = set(model.supports[parent_joint])
        # a master moves the frame through a joint on the chain that mimics it
        support.update(m.master_id for m in mimic.values() if m.joint_id in support)
        for name, jid in zip(names, joint_ids, strict=True):
            if jid not in support:
                raise InvalidTask(
                    f"joint {name!r} does not move frame {frame!r}; joints on its chain: "
                    + ", ".join(model.names[j] for j in model.supports[parent_joint][1:])
                )
        if q_locked is None:
            q = robot.rest()
        else:
            q = robot.check_configuration(q_locked, "q_locked")
        q.setflags(write=False)
        return cls(
            frame=frame,
            frame_id=frame_id,
            axes=parsed_axes,
            rows=tuple(TASK_AXES.index(a) for a in parsed_axes),
            joints=names,
            v_indices=tuple(int(model.joints[j].idx_v) for j in joint_ids),
            q_indices=tuple(int(model.joints[j].idx_q) for j in joint_ids),
            q_sizes=tuple(int(model.joints[j].nq) for j in joint_ids),
            q_locked=q,
        )

    @property
    def dim(self) -> int:
        """Number of task axes m."""
        return len(self.axes)

    @property
    def n_joints(self) -> int:
        """Number of active joints n."""
        return len(self.joints)

    @property
    def position_rows(self) -> np.ndarray:
        """Indices (into the task vector) of the position axes."""
        return np.array([k for k, r in enumerate(self.rows) if r < 3], dtype=int)

    @property
    def has_orientation(self) -> bool:
        """Whether any task axis is an orientation axis."""
        return any(r >= 3 for r in self.rows)

    def configuration(self, q_active: object) -> np.ndarray:
        """Full configuration (nq,) from the active joints' positions (n,) [rad or m]."""
        try:
            values = np.asarray(q_active, dtype=float)
        except (TypeError, ValueError) as error:
            raise InvalidArgument(
                "q_active", f"expected numbers, got {q_active!r} ({error})"
            ) from None
        if values.shape != (self.n_joints,):
            raise InvalidArgument(
                "q_active",
                f"expected {self.n_joints} values ({', '.join(self.joints)}), "
                f"got shape {values.shape}",
            )
        q = self.q_locked.copy()
        for value, index, size in zip(values, self.q_indices, self.q_sizes, strict=True):
            if size == 1:
                q[index] = value
            else:  # continuous joint: (cos, sin)
                q[index : index + 2] = np.cos(value), np.sin(value)
        return q

    def active(self, q: np.ndarray) -> np.ndarray:
        """Active joints' positions (n,) [rad or m] from a full configuration (nq,)."""
        q = np.asarray(q)
        return np.array(
            [
                q[i] if size == 1 else np.arctan2(q[i + 1], q[i])
                for i, size in zip(self.q_indices, self.q_sizes, strict=True)
            ]
        )
