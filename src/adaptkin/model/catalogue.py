"""Catalogue of the serial arms shipped by example-robot-data.

example-robot-data (PyPI ``example-robot-data``, 6.0.0 here) ships only data: ``import
example_robot_data`` fails. Its URDFs lie under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots`` and their mesh URIs read
``package://example-robot-data/robots/...``, so the one package directory that resolves them is
the ``share`` folder two levels above ``robots``.

How each entry was chosen:

- The URDF is the plain file that example-robot-data's own loaders use for that robot (no
  ``<xacro:...>`` element outside comments), that :func:`pinocchio.buildModelsFromUrdf` loads with
  every visual and collision mesh found under :attr:`RobotEntry.package_dirs`. The UR entries use
  ``urX_robot.urdf``: ``ur3.urdf`` has no robot name and urdfdom rejects it.
- The end-effector frames are URDF *link* names, that is Pinocchio ``BODY`` frames, the most
  distal rigid link of the arm first: a tool flange or TCP link where the URDF has one.
- :attr:`RobotEntry.joints` is not written by hand: it is the chain of Pinocchio joints from the
  universe to the parent joint of the default end-effector frame, read from the model (all of them
  move: fixed URDF joints become frames). Grippers and fingers that hang off the chain are left
  out, though they stay in the model.

Traps:

- ``so_arm100``'s link ``gripper`` and ``z1``'s link ``gripperStator`` share their name with a
  joint frame; pin 4.1 ``model.getFrameId(name)`` then raises ``ValueError`` ("Several frames
  match the filter"). Look end-effector frames up with
  ``model.getFrameId(name, pinocchio.FrameType.BODY)``.
- ``kinova`` has continuous joints: ``model.nq`` (9) differs from ``model.nv`` (6).
- ``panda``, ``so_arm100``, ``so101``, ``z1`` and ``talos_left_arm`` have gripper joints outside the
  chain, so ``model.nv`` exceeds ``len(entry.joints)``.
"""

from __future__ import annotations

import functools
import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from adaptkin.exceptions import RobotNotFound, URDFError

__all__ = [
    "RobotEntry",
    "available_robots",
    "get_robot",
    "resolve_package_uri",
    "robot_names",
]

_DISTRIBUTION = "example-robot-data"
_ROBOTS_SUBDIR = "cmeel.prefix/share/example-robot-data/robots"
_PACKAGE_SCHEME = "package://"


@dataclass(frozen=True)
class RobotEntry:
    """A robot of the catalogue, ready to load.

    Load it with ``pinocchio.buildModelsFromUrdf(str(entry.urdf_path),
    [str(d) for d in entry.package_dirs])``, or with ``yourdfpy.URDF.load(entry.urdf_path,
    filename_handler=entry.resolve_uri)``.

    Attributes:
        name: Catalogue name, e.g. ``"panda"``.
        urdf_path: Absolute path of the URDF file.
        package_dirs: Directories that resolve the file's ``package://`` URIs.
        end_effector_frames: URDF link names (Pinocchio ``BODY`` frames) usable as end effector,
            the default first.
        joints: Names of the moving joints of the serial chain from the base to the default
            end-effector frame, base first.
        description: One line on the robot and on what the model contains.
    """

    name: str
    urdf_path: Path
    package_dirs: tuple[Path, ...]
    end_effector_frames: tuple[str, ...]
    joints: tuple[str, ...]
    description: str

    @property
    def default_frame(self) -> str:
        """The default end-effector frame, ``end_effector_frames[0]``."""
        return self.end_effector_frames[0]

    def resolve_uri(self, fname: str) -> str:
        """Resolve a ``package://`` URI against :attr:`package_dirs`.

        The signature is that of a yourdfpy ``filename_handler``.

        Args:
            fname: A mesh URI or file name from the URDF.

        Returns:
            The absolute path of the file as a string, or ``fname`` unchanged if it is not a
            ``package://`` URI or names no existing file.
        """
        return resolve_package_uri(fname, self.package_dirs)


@dataclass(frozen=True)
class _Spec:
    """What is written by hand about a robot; the joints are read from the model."""

    urdf: str  # relative to the robots directory of example-robot-data
    frames: tuple[str, ...]
    description: str


_UR_FRAMES = ("tool0", "ee_link", "wrist_3_link")

_SPECS: dict[str, _Spec] = {
    "double_pendulum": _Spec(
        "double_pendulum_description/urdf/double_pendulum.urdf",
        ("link2",),
        "Planar double pendulum, 2 revolute joints about x; no tip frame, link2 is the last link.",
    ),
    "kinova": _Spec(
        "kinova_description/robots/kinova.urdf",
        ("j2s6s200_end_effector", "j2s6s200_link_6"),
        "Kinova Jaco2 j2s6s200, 6 joints (1, 4, 6 continuous: nq 9, nv 6); fingers fixed.",
    ),
    "panda": _Spec(
        "panda_description/urdf/panda.urdf",
        ("panda_hand", "panda_hand_tcp", "panda_link8"),
        "Franka Emika Panda, 7 revolute joints, Franka Hand with 2 prismatic fingers off-chain.",
    ),
    "so101": _Spec(
        "so_arm_description/urdf/so101.urdf",
        ("gripper_frame_link", "gripper_link"),
        "SO-ARM101 (LeRobot), 5 revolute joints; the revolute jaw joint is off-chain.",
    ),
    "so_arm100": _Spec(
        "so_arm_description/urdf/so100.urdf",
        ("gripper", "wrist"),
        "SO-ARM100, 5 revolute joints; jaw joint off-chain. Link 'gripper' is also a joint name.",
    ),
    "talos_left_arm": _Spec(
        "talos_data/robots/talos_left_arm.urdf",
        ("gripper_left_base_link", "wrist_left_ft_tool_link", "arm_left_7_link"),
        "TALOS left arm from arm_left_1_link (shoulder joint 1 absent), 6 revolute joints; "
        "gripper joint off-chain.",
    ),
    "ur3": _Spec(
        "ur_description/urdf/ur3_robot.urdf",
        _UR_FRAMES,
        "Universal Robots UR3, 6 revolute joints, tool0 at the flange.",
    ),
    "ur5": _Spec(
        "ur_description/urdf/ur5_robot.urdf",
        _UR_FRAMES,
        "Universal Robots UR5, 6 revolute joints, tool0 at the flange.",
    ),
    "ur10": _Spec(
        "ur_description/urdf/ur10_robot.urdf",
        _UR_FRAMES,
        "Universal Robots UR10, 6 revolute joints, tool0 at the flange.",
    ),
    "xarm7": _Spec(
        "xarm_description/urdf/xarm7.urdf",
        ("link_eef", "link7"),
        "UFactory xArm7, 7 revolute joints, no gripper.",
    ),
    "z1": _Spec(
        "z1_description/urdf/z1.urdf",
        ("gripperStator", "link06"),
        "Unitree Z1, 6 revolute joints; gripper joint off-chain. Link 'gripperStator' is also "
        "a joint frame name.",
    ),
}


def robot_names() -> list[str]:
    """Names of the catalogue's robots, sorted."""
    return sorted(_SPECS)


def get_robot(name: str) -> RobotEntry:
    """Look a robot up in the catalogue.

    Args:
        name: Catalogue name, one of :func:`robot_names`.

    Returns:
        The robot's entry, with its chain joints read from the URDF (cached).

    Raises:
        RobotNotFound: ``name`` is not in the catalogue; the error lists the valid names.
        URDFError: example-robot-data is missing, or its URDF lacks what the entry expects.
    """
    if name not in _SPECS:
        raise RobotNotFound(name, robot_names())
    return _build_entry(name)


def available_robots() -> list[RobotEntry]:
    """Entries of every robot of the catalogue, sorted by name."""
    return [get_robot(name) for name in robot_names()]


def resolve_package_uri(fname: str, package_dirs: tuple[Path, ...] | list[Path]) -> str:
    """Resolve a ``package://<package>/<path>`` URI as ``<package_dir>/<package>/<path>``.

    This is the rule Pinocchio applies to ``package_dirs``; the first directory holding the file
    wins.

    Args:
        fname: A URI or file name.
        package_dirs: Directories to search, in order.

    Returns:
        The resolved absolute path as a string, or ``fname`` unchanged if it is not a
        ``package://`` URI or no directory holds the file.
    """
    if not fname.startswith(_PACKAGE_SCHEME):
        return fname
    relative = fname[len(_PACKAGE_SCHEME) :]
    for directory in package_dirs:
        candidate = Path(directory) / relative
        if candidate.is_file():
            return str(candidate)
    return fname


def _robots_dir() -> Path:
    """The ``robots`` directory of the installed example-robot-data."""
    try:
        distribution = importlib.metadata.distribution(_DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as error:
        raise URDFError(
            f"{_DISTRIBUTION} is not installed; `pip install {_DISTRIBUTION}`"
        ) from error
    robots = Path(str(distribution.locate_file(_ROBOTS_SUBDIR)))
    if not robots.is_dir():
        raise URDFError(
            f"{_DISTRIBUTION} {distribution.version} has no {_ROBOTS_SUBDIR} (looked in {robots})"
        )
    return robots


@functools.cache
def _build_entry(name: str) -> RobotEntry:
    spec = _SPECS[name]
    robots = _robots_dir()
    urdf_path = robots / spec.urdf
    if not urdf_path.is_file():
        raise URDFError(f"robot {name!r}: {urdf_path} not found in {_DISTRIBUTION}")
    return RobotEntry(
        name=name,
        urdf_path=urdf_path,
        package_dirs=(robots.parent.parent,),
        end_effector_frames=spec.frames,
        joints=_chain_joints(urdf_path, spec.frames),
        description=spec.description,
    )


def _chain_joints(urdf_path: Path, frames: tuple[str, ...]) -> tuple[str, ...]:
    """Moving joints from the universe to the parent joint of ``frames[0]``, base first.

    Raises:
        URDFError: One of ``frames`` is not a link of the URDF.
    """
    model = pin.buildModelFromUrdf(str(urdf_path))
    for frame in frames:
        if not model.existFrame(frame, pin.FrameType.BODY):
            links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            raise URDFError(f"{urdf_path}: no link {frame!r}; links: {', '.join(links)}")
    joint_id = model.frames[model.getFrameId(frames[0], pin.FrameType.BODY)].parentJoint
    chain = []
    while joint_id > 0:
        chain.append(model.names[joint_id])
        joint_id = model.parents[joint_id]
    return tuple(reversed(chain))
