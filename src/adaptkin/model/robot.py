"""The robot model: a URDF loaded through Pinocchio, with the names of the URDF kept.

A :class:`Robot` is the one stateful object that owns a Pinocchio model. The nominal robot and
its estimated twin are two :class:`Robot` instances; regressors, control and update laws are
functions of them (see :mod:`adaptkin.model.regressor`, :mod:`adaptkin.control.controller`).

Frames: Pinocchio's world frame is the URDF root link's frame. Units: metres and radians.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import FrameNotFound, InvalidArgument, JointNotFound, URDFError
from adaptkin.model.mimic import Mimic, mimic_joints

#: Pinocchio joint types that adaptkin can drive as one active joint of a task.
ONE_DOF_JOINT_PREFIXES = ("JointModelR", "JointModelP")


#: Frame types tried, in order, when a frame is looked up by name.
FRAME_LOOKUP_ORDER = (
    pin.FrameType.BODY,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.OP_FRAME,
    pin.FrameType.JOINT,
    pin.FrameType.SENSOR,
)


class URDFWarning(UserWarning):
    """A URDF was loaded with a stated approximation (e.g. mimic joints left independent)."""


def _mimic_relations(root: Any) -> list[tuple[str, str]]:
    """``(mimic joint, master)`` of every joint with a ``<mimic>`` element of the URDF whose
    parsed ``<robot>`` element is ``root``."""
    return [(j.get("name"), m.get("joint")) for j in root.iter("joint")
            for m in j.findall("mimic")]  # fmt: skip


def _build_model(path: Path, root: Any) -> pin.Model:
    """Pinocchio's model of the URDF, with mimic joints following their masters.

    ``root``: the file's parsed ``<robot>`` element (:func:`_check_urdf_xml`). Pinocchio
    numbers joints depth first, a link's children in the order of their joint names,
    and accepts a mimic joint only after its master. A URDF whose mimic joint comes first (the
    TALOS gripper of example-robot-data: ``gripper_left_inner_double_joint`` sorts before its
    master ``gripper_left_joint``) is loaded without mimic support, every mimic joint then an
    independent joint (locked at its neutral position unless a log names it), with a
    :class:`URDFWarning` naming them; chains without them are unaffected.
    """
    try:
        return pin.buildModelFromUrdf(str(path), mimic=True)
    except (RuntimeError, ValueError) as error:
        if "mimic" not in str(error):
            raise
        model = pin.buildModelFromUrdf(str(path))
        names = [f"{joint} (mimics {master})" for joint, master in _mimic_relations(root)]
        warnings.warn(
            f"{path}: Pinocchio cannot load its mimic joints ({error}: it needs a mimic joint "
            f"after its master, children ordered by joint name); loaded them as independent "
            f"joints, locked at their neutral position unless a log names them: "
            f"{', '.join(names)}. Chains without them are unaffected.",
            URDFWarning,
            stacklevel=3,
        )
        return model


def _check_urdf_xml(path: Path) -> Any:
    """The file's parsed ``<robot>`` element; files that are not URDF XML are rejected before
    Pinocchio's parser prints to stderr."""
    from lxml import etree

    try:
        root = etree.parse(str(path)).getroot()
    except (etree.XMLSyntaxError, OSError) as error:
        raise URDFError(f"{path} is not well-formed XML: {error}") from error
    if root.tag != "robot":
        raise URDFError(f"{path}: the root element is <{root.tag}>, a URDF's is <robot>")
    return root


@dataclass
class Robot:
    """A kinematic tree loaded from URDF.

    Attributes:
        model: The Pinocchio model. Owned by this object; use :meth:`copy` for an independent one.
        urdf_path: The URDF file the model was read from, if any.
        package_dirs: Folders used to resolve ``package://`` URIs of the URDF's meshes.
        name: The robot's name (URDF ``<robot name=...>``).
    """

    model: pin.Model
    urdf_path: Path | None = None
    package_dirs: tuple[Path, ...] = ()
    name: str = ""
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        if not self.name:
            self.name = self.model.name

    @classmethod
    def from_urdf(cls, urdf_path: str | Path, package_dirs: Sequence[str | Path] = ()) -> Robot:
        """Load a robot from a URDF file.

        Args:
            urdf_path: Path to the URDF file.
            package_dirs: Folders that contain the packages named by ``package://`` URIs. Only
                needed for meshes (viewer); the kinematics never reads them.

        Returns:
            The robot, with Pinocchio joint and frame names equal to the URDF's joint and link
            names (fixed URDF joints become frames of type ``FIXED_JOINT``). Joints with a
            ``<mimic>`` element follow their master (Pinocchio's mimic joints, no coordinate of
            their own; :mod:`adaptkin.model.mimic`); where Pinocchio cannot load them (a mimic
            joint before its master in its order), they are independent joints, and a
            :class:`URDFWarning` names them.

        Raises:
            URDFError: The file does not exist (a catalogue name says to use
                :meth:`from_catalogue`) or Pinocchio cannot parse it.
        """
        path = Path(urdf_path)
        if not path.is_file():
            from adaptkin.model.catalogue import robot_names

            if str(urdf_path) in robot_names():
                raise URDFError(
                    f"URDF file not found: {path}; {str(urdf_path)!r} is a catalogue arm: "
                    f"Robot.from_catalogue({str(urdf_path)!r})"
                )
            raise URDFError(f"URDF file not found: {path}")
        root = _check_urdf_xml(path)
        try:
            model = _build_model(path, root)
        except (RuntimeError, ValueError) as error:
            raise URDFError(f"Pinocchio cannot parse {path}: {error}") from error
        return cls(model, path, tuple(Path(d) for d in package_dirs))

    @classmethod
    def from_catalogue(cls, name: str, package_dirs: Sequence[str | Path] = ()) -> Robot:
        """Load an arm of the catalogue (example-robot-data) by name.

        Args:
            name: Catalogue name, e.g. ``"ur5"`` (``adaptkin robots`` lists them, with their
                joints and end-effector frames; :func:`adaptkin.model.catalogue.robot_names`).
            package_dirs: Extra folders for ``package://`` URIs (the catalogue's come first).

        Returns:
            The robot, named ``name``, its mesh folders set.

        Raises:
            RobotNotFound: Unknown name (the error lists the valid ones).
            URDFError: example-robot-data is missing or its URDF cannot be read.
        """
        from adaptkin.model.catalogue import get_robot

        entry = get_robot(name)
        dirs = tuple(entry.package_dirs) + tuple(Path(d) for d in package_dirs)
        robot = cls.from_urdf(entry.urdf_path, dirs)
        robot.name = entry.name
        return robot

    def copy(self) -> Robot:
        """Return an independent robot whose model can be edited without touching this one."""
        return Robot(self.model.copy(), self.urdf_path, self.package_dirs, self.name)

    # ----------------------------------------------------------------- names
    @property
    def frame_names(self) -> list[str]:
        """Names of all frames (links, joints, fixed joints), in model order."""
        return [frame.name for frame in self.model.frames]

    @property
    def link_names(self) -> list[str]:
        """Names of the URDF links (Pinocchio BODY frames)."""
        return [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints, in model order (``universe`` excluded)."""
        return list(self.model.names)[1:]

    @property
    def fixed_joint_names(self) -> list[str]:
        """Names of the URDF's fixed joints (Pinocchio ``FIXED_JOINT`` frames)."""
        return [
            f.name
            for f in self.model.frames
            if f.type == pin.FrameType.FIXED_JOINT and f.name != "universe"
        ]

    @property
    def mimic(self) -> dict[str, Mimic]:
        """Mimic joint name -> its relation ``q = multiplier * q_master + offset`` (URDF
        ``<mimic>``); these joints have no coordinate in ``q`` and follow their master."""
        return mimic_joints(self.model)

    @property
    def one_dof_joint_names(self) -> list[str]:
        """Moving joints with one degree of freedom (revolute, continuous, prismatic)."""
        return [
            name
            for jid, name in enumerate(self.model.names)
            if jid > 0
            and self.model.joints[jid].nv == 1
            and self.model.joints[jid].shortname().startswith(ONE_DOF_JOINT_PREFIXES)
        ]

    def frame_id(self, name: str) -> int:
        """Index of a frame, with an error listing valid names when it does not exist.

        A URDF may give a link and a joint the same name (so_arm100's ``gripper``); Pinocchio 4.1's
        ``getFrameId(name)`` then raises. The link (BODY frame) wins, then a fixed joint, then
        any other frame of that name.

        Raises:
            FrameNotFound: No frame has this name.
        """
        for frame_type in FRAME_LOOKUP_ORDER:
            if self.model.existFrame(name, frame_type):
                return int(self.model.getFrameId(name, frame_type))
        raise FrameNotFound(name, self.frame_names)

    def joint_id(self, name: str) -> int:
        """Index of a moving joint.

        Raises:
            JointNotFound: No moving joint has this name (fixed joints are not moving joints).
        """
        if not self.model.existJointName(name):
            raise JointNotFound(name, self.joint_names, kind="moving joint")
        return int(self.model.getJointId(name))

    # ---------------------------------------------------------- configurations
    def neutral(self) -> np.ndarray:
        """The neutral configuration, shape (nq,)."""
        return pin.neutral(self.model)

    def rest(self) -> np.ndarray:
        """The neutral configuration (nq,), but every one-coordinate joint whose neutral value
        (0) lies outside its URDF position limits at the middle of its range: where a task's
        locked joints stand by default (the Kinova Jaco2's joint 2 is limited to
        [0.82, 5.46] rad, and at 0 the arm would pass through itself)."""
        q = self.neutral()
        model = self.model
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq != 1:
                continue
            i = joint.idx_q
            lower, upper = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if np.isfinite(lower) and np.isfinite(upper) and not lower <= q[i] <= upper:
                q[i] = 0.5 * (lower + upper)
        return q

    def check_configuration(self, q: object, argument: str = "q") -> np.ndarray:
        """Convert a configuration to a float array of shape (nq,), or raise.

        Raises:
            InvalidArgument: Not numbers, wrong shape or non-finite entries.
        """
        try:
            array = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as error:
            raise InvalidArgument(argument, f"expected numbers, got {q!r} ({error})") from None
        if array.shape != (self.model.nq,):
            raise InvalidArgument(argument, f"expected shape ({self.model.nq},), got {array.shape}")
        if not np.all(np.isfinite(array)):
            raise InvalidArgument(argument, f"non-finite entries: {array}")
        return array

    def configurations(
        self, joints: Sequence[str], positions: np.ndarray, locked: np.ndarray | None = None
    ) -> np.ndarray:
        """Full configurations (K, nq) from the positions (K, n) [rad, m] of the named joints.

        The other joints keep ``locked`` (nq,) (default: neutral). A continuous joint's angle
        goes into Pinocchio's ``(cos, sin)`` pair. Mimic joints have no coordinate: they follow
        their masters, and their columns, if given (a log may hold them), are ignored.

        Raises:
            JointNotFound: A name is not a joint of the model.
            InvalidArgument: ``positions`` is not (K, len(joints)), a joint has neither one
                nor two coordinates, or a mimic joint is given without its master.
        """
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != len(joints):
            raise InvalidArgument(
                "positions", f"expected (K, {len(joints)}) values, got shape {positions.shape}"
            )
        base = self.neutral() if locked is None else np.asarray(locked, dtype=float)
        q = np.repeat(base[None, :], len(positions), axis=0)
        mimic = self.mimic
        orphans = [n for n in joints if n in mimic and mimic[n].master not in joints]
        if orphans:
            masters = ", ".join(sorted({mimic[n].master for n in orphans}))
            raise InvalidArgument(
                "joints",
                f"{', '.join(orphans)} mimic {masters} (URDF <mimic>), which is not given: their "
                f"positions follow from {masters}; give {masters} instead",
            )
        for k, name in enumerate(joints):
            joint = self.model.joints[self.joint_id(name)]
            i = joint.idx_q
            if name in mimic:
                continue
            if joint.nq == 1:
                q[:, i] = positions[:, k]
            elif joint.nq == 2:  # continuous: (cos, sin)
                q[:, i], q[:, i + 1] = np.cos(positions[:, k]), np.sin(positions[:, k])
            else:
                raise InvalidArgument("joints", f"joint {name!r} has {joint.nq} coordinates")
        return q

    def joint_positions(self, joints: Sequence[str], configurations: np.ndarray) -> np.ndarray:
        """Positions (K, n) [rad, m] of the named joints in full configurations (K, nq): the
        inverse of :meth:`configurations`; a continuous joint's angle is
        ``atan2(sin, cos)`` in ``(-pi, pi]``.

        Raises:
            JointNotFound: A name is not a joint of the model.
            InvalidArgument: ``configurations`` is not (K, nq), or a joint has neither one nor
                two coordinates.
        """
        q = np.asarray(configurations, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.model.nq:
            raise InvalidArgument(
                "configurations", f"expected (K, {self.model.nq}) values, got shape {q.shape}"
            )
        out = np.empty((len(q), len(joints)))
        for k, name in enumerate(joints):
            joint = self.model.joints[self.joint_id(name)]
            i = joint.idx_q
            if joint.nq == 1:
                out[:, k] = q[:, i]
            elif joint.nq == 2:  # continuous: (cos, sin)
                out[:, k] = np.arctan2(q[:, i + 1], q[:, i])
            else:
                raise InvalidArgument("joints", f"joint {name!r} has {joint.nq} coordinates")
        return out

    def frame_position(self, q: np.ndarray, frame: str | int) -> np.ndarray:
        """World position [m] of a frame at configuration ``q``, shape (3,)."""
        fid = self.frame_id(frame) if isinstance(frame, str) else frame
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].translation.copy()

    def frame_pose(self, q: np.ndarray, frame: str | int) -> pin.SE3:
        """World pose of a frame at configuration ``q`` (a copy)."""
        fid = self.frame_id(frame) if isinstance(frame, str) else frame
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[fid])
