"""Write a URDF whose joint origins carry calibrated values, keeping everything else.

The public entry points: :func:`write_calibrated_urdf` and :func:`calibrated_urdf_bytes` (new
joint origins, optionally a world link), :func:`add_world_link` (a world link alone) and
:func:`read_joint_origins`; with :func:`fold_joint_offset`, :func:`origin_matrix` and
:data:`RIGID_TOLERANCE`, re-exported from :mod:`adaptkin.calibration.urdf_origins`; and, for the
translation model, :func:`export_urdf` and :func:`export_urdf_bytes` (a URDF with a
:class:`~adaptkin.model.parameters.ParameterSet`'s values on its joints' origins). This module
checks the request against the source (joint names, the world link's name and the single root
link); :mod:`adaptkin.calibration.urdf_origins` holds the values of origins and
:mod:`adaptkin.calibration.urdf_splice` the edit of the file.

Conventions (those of the URDF):

* A joint ``<origin xyz rpy>`` is the pose of the joint frame in its parent link frame: the
  homogeneous transform ``O = [R, xyz; 0, 1]`` mapping joint-frame coordinates to parent-link
  coordinates, with ``xyz`` in [m] and ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` for
  ``rpy = (roll, pitch, yaw)`` in [rad] (fixed axes x, then y, then z).
* A rotation given as a matrix is written as ``rpy = pinocchio.rpy.matrixToRpy(R)``; numbers are
  written with ``repr`` precision: reading the file back gives the same floats.
* :func:`add_world_link` (or ``world_link=`` of :func:`write_calibrated_urdf`) adds a new root
  link, the measurement (tracker) frame, and a fixed joint ``<world_link>_to_<root>`` whose
  origin is the pose of the URDF's old root link in that frame.

What is kept: the calibrated file differs from its source only in the values written, i.e. the
``xyz`` (and, for a full origin, ``rpy``) attribute values of the patched joints' ``<origin>``,
an attribute or ``<origin>`` element inserted where the source has none, and the inserted world
link and joint; every other byte is kept, or, for a document the text splice cannot follow, every
element, attribute and comment (see :mod:`adaptkin.calibration.urdf_splice`). Only the top-level
``<joint>`` children of ``<robot>`` are joints: those inside ``<transmission>`` are never touched.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from lxml import etree

from adaptkin.calibration.urdf_origins import (
    RIGID_TOLERANCE,
    OriginText,
    finite_vector,
    fold_joint_offset,
    format_vector,
    origin_matrix,
    origin_text,
    parse_vector,
)
from adaptkin.calibration.urdf_splice import (
    WorldLink,
    edited_bytes,
    parse,
    read_bytes,
    top_level_joints,
)
from adaptkin.exceptions import InvalidArgument, JointNotFound, URDFError
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot

__all__ = [
    "RIGID_TOLERANCE",
    "add_world_link",
    "calibrated_urdf_bytes",
    "export_urdf",
    "export_urdf_bytes",
    "fold_joint_offset",
    "origin_matrix",
    "read_joint_origins",
    "write_calibrated_urdf",
]


def write_calibrated_urdf(
    source: str | Path,
    destination: str | Path,
    origins: Mapping[str, Any],
    *,
    world_link: str | None = None,
    base_xyz: npt.ArrayLike | None = None,
    base_rpy: npt.ArrayLike | None = None,
) -> Path:
    """Copy a URDF, replacing some joint origins.

    Each value of ``origins`` is one of:

    * ``(x, y, z)``: the new ``xyz`` of the joint's ``<origin>``; its ``rpy`` is kept.
    * ``(xyz, rpy)``: the new ``xyz`` [m] and ``rpy`` [rad], written as given.
    * a 4x4 homogeneous matrix (or a ``pinocchio.SE3``): the new origin, parent link frame ->
      joint frame; ``xyz`` is its translation and ``rpy`` is computed from its rotation
      (``R = Rz(yaw) Ry(pitch) Rx(roll)``). It must be rigid to :data:`RIGID_TOLERANCE`.

    Values are written with ``repr`` precision, so that reading them back gives the same floats.
    A joint without ``<origin>`` gets one (``rpy="0 0 0"`` if only ``xyz`` is given); a missing
    ``xyz`` or ``rpy`` attribute is added. Everything else in the file is kept byte for byte.

    Args:
        source: URDF file to read.
        destination: File to write; may be ``source`` itself.
        origins: Joint name -> new origin, expressed in the joint's parent link frame, as the
            URDF ``<origin>``.
        world_link: If given, also add this link as the new root, with a fixed joint
            ``<world_link>_to_<root>`` to the old root link, as :func:`add_world_link`.
        base_xyz: With ``world_link``: translation [m] of the old root link in ``world_link``.
        base_rpy: With ``world_link``: rotation (roll, pitch, yaw) [rad] of the old root link in
            ``world_link``.

    Returns:
        The path written, ``Path(destination)``.

    Raises:
        JointNotFound: A name of ``origins`` is not a joint of the URDF; lists the joints.
        InvalidArgument: ``origins`` is not a mapping; a value is none of the forms above, is not
            finite or is not a rigid transform (the message names the joint and the defect);
            ``world_link`` is already a link, or is given without ``base_xyz`` and ``base_rpy``
            (or they without it).
        URDFError: ``source`` cannot be read or parsed, has no single root link (with
            ``world_link``), or ``destination`` cannot be written.
    """
    destination = Path(destination)
    spliced = calibrated_urdf_bytes(
        source, origins, world_link=world_link, base_xyz=base_xyz, base_rpy=base_rpy
    )
    try:
        destination.write_bytes(spliced)
    except OSError as error:
        raise URDFError(f"cannot write {destination}: {error}") from error
    return destination


def calibrated_urdf_bytes(
    source: str | Path,
    origins: Mapping[str, Any],
    *,
    world_link: str | None = None,
    base_xyz: npt.ArrayLike | None = None,
    base_rpy: npt.ArrayLike | None = None,
) -> bytes:
    """The content of the calibrated copy of ``source`` (:func:`write_calibrated_urdf`, same
    arguments and errors), unwritten: the file's bytes in the source's encoding."""
    source = Path(source)
    raw = read_bytes(source)
    tree = parse(raw, source)
    root = tree.getroot()
    joints = top_level_joints(root, source)
    texts = _validated_origins(origins, joints)
    world = _validated_world_link(world_link, base_xyz, base_rpy, root, joints, source)
    return edited_bytes(raw, tree, joints, texts, world)


def add_world_link(
    source: str | Path,
    destination: str | Path,
    world_link: str,
    base_xyz: npt.ArrayLike,
    base_rpy: npt.ArrayLike,
) -> Path:
    """Copy a URDF, adding a new root link: the measurement frame.

    The new link ``world_link`` is inserted at the top of ``<robot>``, followed by
    ``<joint name="<world_link>_to_<root>" type="fixed">`` with ``<parent link="<world_link>"/>``,
    ``<child link="<root>"/>`` (the URDF's current root link) and
    ``<origin xyz="base_xyz" rpy="base_rpy"/>``: the pose of the old root link in the new one.
    Every other byte of the file is kept.

    Args:
        source: URDF file to read.
        destination: File to write; may be ``source`` itself.
        world_link: Name of the new root link; must not be a link of ``source``.
        base_xyz: Translation [m] of the old root link in ``world_link``.
        base_rpy: Rotation (roll, pitch, yaw) [rad] of the old root link in ``world_link``,
            ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Returns:
        The path written, ``Path(destination)``.

    Raises:
        InvalidArgument: ``world_link`` is empty or already a link of ``source`` (or the joint
            name is taken), or ``base_xyz``/``base_rpy`` are not 3 finite floats.
        URDFError: ``source`` cannot be read or parsed, has not exactly one root link, or
            ``destination`` cannot be written.
    """
    return write_calibrated_urdf(
        source, destination, {}, world_link=world_link, base_xyz=base_xyz, base_rpy=base_rpy
    )


def read_joint_origins(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read the origin of every joint of a URDF.

    Args:
        path: URDF file.

    Returns:
        Joint name -> ``(xyz, rpy)``, in document order: ``xyz`` the translation in [m] and
        ``rpy`` the roll-pitch-yaw angles in [rad] of the joint frame in its parent link frame,
        each of shape (3,). A missing ``<origin>`` or attribute reads as zeros, as in URDF.

    Raises:
        URDFError: The file cannot be read or parsed, or an origin is not 3 numbers.
    """
    path = Path(path)
    tree = parse(read_bytes(path), path)
    result = {}
    for name, joint in top_level_joints(tree.getroot(), path).items():
        origin = joint.find("origin")
        attributes = {} if origin is None else origin.attrib
        result[name] = (
            parse_vector(attributes.get("xyz"), f"{path}: joint {name!r} origin xyz"),
            parse_vector(attributes.get("rpy"), f"{path}: joint {name!r} origin rpy"),
        )
    return result


def _validated_origins(
    origins: Mapping[str, Any], joints: Mapping[str, etree._Element]
) -> dict[str, OriginText]:
    """Check ``origins`` and format each new origin as URDF text."""
    if not isinstance(origins, Mapping):
        raise InvalidArgument(
            "origins", f"expected a mapping joint name -> origin, got {origins!r}"
        )
    texts = {}
    for name, value in origins.items():
        if name not in joints:
            raise JointNotFound(name, joints)
        texts[name] = origin_text(value, f"origins[{name!r}]")
    return texts


def _validated_world_link(
    world_link: str | None,
    base_xyz: npt.ArrayLike | None,
    base_rpy: npt.ArrayLike | None,
    root: etree._Element,
    joints: Mapping[str, etree._Element],
    path: Path,
) -> WorldLink | None:
    """Check the world link request; None if there is none."""
    if world_link is None:
        if base_xyz is not None or base_rpy is not None:
            raise InvalidArgument("world_link", "base_xyz and base_rpy need a world_link name")
        return None
    if base_xyz is None or base_rpy is None:
        raise InvalidArgument(
            "world_link",
            "needs base_xyz and base_rpy: the pose of the URDF root link in the new link",
        )
    if not isinstance(world_link, str) or not world_link:
        raise InvalidArgument("world_link", f"expected a non-empty link name, got {world_link!r}")
    links = [link.get("name") for link in root.findall("link")]
    if world_link in links:
        raise InvalidArgument(
            "world_link", f"{world_link!r} is already a link of {path}; choose another name"
        )
    children = {child.get("link") for joint in joints.values() for child in joint.findall("child")}
    roots = [name for name in links if name is not None and name not in children]
    if len(roots) != 1:
        raise URDFError(
            f"{path}: expected one root link (a link that is no joint's child), found {roots}"
        )
    joint = f"{world_link}_to_{roots[0]}"
    if joint in joints:
        raise InvalidArgument("world_link", f"the joint {joint!r} already exists in {path}")
    origin = OriginText(
        format_vector(finite_vector(base_xyz, "base_xyz", "[m]")),
        format_vector(finite_vector(base_rpy, "base_rpy", "[rad]")),
    )
    return WorldLink(world_link, joint, roots[0], origin)


def _patch(
    nominal: Robot, parameters: ParameterSet, phi: np.ndarray
) -> tuple[Path, dict[str, tuple[float, ...]]]:
    """``nominal``'s URDF file, and joint name -> origin translation [m] of the joints of
    ``parameters`` with ``phi`` on them."""
    if nominal.urdf_path is None:
        raise InvalidArgument("nominal", "was not loaded from a URDF file; nothing to patch")
    model = parameters.apply(nominal, phi).model
    origins = {joint: tuple(xyz.tolist()) for joint, xyz in parameters.origins(model).items()}
    return Path(nominal.urdf_path), origins


def export_urdf(
    nominal: Robot, parameters: ParameterSet, phi: np.ndarray, destination: str | Path
) -> Path:
    """Write ``nominal``'s URDF with ``phi`` on ``parameters`` (only their joints' origins change).

    Raises:
        InvalidArgument: The nominal robot was not loaded from a URDF file.
    """
    source, origins = _patch(nominal, parameters, phi)
    return write_calibrated_urdf(source, destination, origins)


def export_urdf_bytes(nominal: Robot, parameters: ParameterSet, phi: np.ndarray) -> bytes:
    """The content :func:`export_urdf` writes, unwritten.

    Raises:
        InvalidArgument: The nominal robot was not loaded from a URDF file.
    """
    source, origins = _patch(nominal, parameters, phi)
    return calibrated_urdf_bytes(source, origins)
