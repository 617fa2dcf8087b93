"""Write a URDF whose joint origins carry calibrated values, keeping everything else.

Conventions (those of the URDF):

* A joint ``<origin xyz rpy>`` is the pose of the joint frame in its parent link frame: the
  homogeneous transform ``O = [R, xyz; 0, 1]`` mapping joint-frame coordinates to parent-link
  coordinates, with ``xyz`` in [m] and ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` for
  ``rpy = (roll, pitch, yaw)`` in [rad] (fixed axes x, then y, then z). The child link frame at
  configuration ``q`` is ``O @ Rot(axis, q)`` (revolute, continuous) or ``O @ Trans(q * axis)``
  (prismatic), the axis being expressed in the joint frame.
* A rotation given as a matrix is written as ``rpy = pinocchio.rpy.matrixToRpy(R)``, which
  rebuilds ``R`` to round-off, gimbal lock (pitch = +-pi/2) included.
* Numbers are written with ``repr`` precision: reading the file back gives the same floats.
* :func:`add_world_link` (or ``world_link=`` of :func:`write_calibrated_urdf`) adds a new root
  link, the measurement (tracker) frame, and a fixed joint ``<world_link>_to_<root>`` whose
  origin is the pose of the URDF's old root link in that frame.

What is kept: the calibrated file differs from its source only in the values written, i.e. the
``xyz`` (and, for a full origin, ``rpy``) attribute values of the patched joints' ``<origin>``,
an attribute or ``<origin>`` element inserted where the source has none, and the inserted world
link and joint. Meshes and their ``package://`` URIs, limits, ``<mimic>``, ``<transmission>``,
``<gazebo>``, ``<calibration>``, ``<safety_controller>``, comments and the origins of the other
joints are kept. yourdfpy's writer drops the tags it does not model, so it is not used.

The source is parsed with lxml, which finds the joints and validates the request, and the edit is
made twice: on the lxml tree, and as a splice of the source text that replaces only the attribute
values (or inserts the missing attributes, ``<origin>`` elements and world link). The splice
keeps the file byte-for-byte elsewhere: quotes, line endings, the XML declaration, ``<tag />``
spacing. It is written only if it parses to the same canonical XML (C14N) as the edited tree;
otherwise (a document the splice cannot follow, e.g. one with an internal DTD) the edited tree is
serialised by lxml, which keeps every element, attribute and comment but not the source's
formatting.

Only the top-level ``<joint>`` children of ``<robot>`` are joints: the ``<joint>`` elements inside
``<transmission>`` are references and are never touched.
"""

from __future__ import annotations

import codecs
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from lxml import etree

from adaptkin.exceptions import InvalidArgument, JointNotFound, URDFError

__all__ = [
    "RIGID_TOLERANCE",
    "add_world_link",
    "calibrated_urdf_bytes",
    "fold_joint_offset",
    "origin_matrix",
    "read_joint_origins",
    "write_calibrated_urdf",
]

RIGID_TOLERANCE = 1e-9
"""Largest deviation of a 4x4 from a rigid transform that is accepted (R^T R, det R, last row)."""

_EXPECTED_ORIGIN = (
    "expected xyz (3 floats, [m]), a pair (xyz, rpy) ([m], [rad]) or a 4x4 rigid transform"
)
_ATTRIBUTES = r"(?:\s+[^\s=/>]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*\s*"
_ROBOT_START = re.compile(r"<robot(?=[\s/>])" + _ATTRIBUTES + r"(/?)>")
_JOINT_START = re.compile(r"<joint(?=[\s/>])" + _ATTRIBUTES + r"(/?)>")
_JOINT_END = re.compile(r"</joint\s*>")
_ORIGIN_TAG = re.compile(r"<origin(?=[\s/>])" + _ATTRIBUTES + r"/?>")
_ORIGIN_ATTRIBUTE = {
    name: re.compile(r"(\s" + name + r"\s*=\s*)([\"'])(.*?)\2", re.DOTALL)
    for name in ("xyz", "rpy")
}
_UNPARSED = re.compile(r"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>", re.DOTALL)


@dataclass(frozen=True)
class _OriginText:
    """URDF text of a new origin; ``rpy`` None keeps the source's rotation."""

    xyz: str
    rpy: str | None


@dataclass(frozen=True)
class _WorldLink:
    """The link and fixed joint to insert above the old root link."""

    link: str
    joint: str
    root: str
    origin: _OriginText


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
    raw = _read_bytes(source)
    tree = _parse(raw, source)
    root = tree.getroot()
    joints = _top_level_joints(root, source)
    texts = _validated_origins(origins, joints)
    world = _validated_world_link(world_link, base_xyz, base_rpy, root, joints, source)
    spliced = _splice(raw, tree, joints, texts, world)
    for name, text in texts.items():
        _set_origin(joints[name], text)
    if world is not None:
        _insert_world_link(root, world)
    if spliced is None or not _same_document(spliced, tree):
        spliced = _serialise(tree)
    return spliced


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
            :func:`origin_matrix` of :func:`read_joint_origins`); a ``pinocchio.SE3`` is accepted.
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
    direction = _vector(axis, "axis", "[-]")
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
    matrix[:3, :3] = pin.rpy.rpyToMatrix(_vector(rpy, "rpy", "[rad]"))
    matrix[:3, 3] = _vector(xyz, "xyz", "[m]")
    return matrix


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
    tree = _parse(_read_bytes(path), path)
    result = {}
    for name, joint in _top_level_joints(tree.getroot(), path).items():
        origin = joint.find("origin")
        attributes = {} if origin is None else origin.attrib
        result[name] = (
            _parse_vector(attributes.get("xyz"), f"{path}: joint {name!r} origin xyz"),
            _parse_vector(attributes.get("rpy"), f"{path}: joint {name!r} origin rpy"),
        )
    return result


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as error:
        raise URDFError(f"cannot read {path}: {error}") from error


def _parse(raw: bytes, path: Path) -> etree._ElementTree:
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=True)
    try:
        root = etree.fromstring(raw, parser, base_url=str(path))
    except etree.XMLSyntaxError as error:
        raise URDFError(f"{path} is not well-formed XML: {error}") from error
    if root.tag != "robot":
        raise URDFError(f"{path}: root element is <{root.tag}>, not <robot>")
    return root.getroottree()


def _top_level_joints(root: etree._Element, path: Path) -> dict[str, etree._Element]:
    joints: dict[str, etree._Element] = {}
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name is None:
            raise URDFError(f"{path}: a <joint> on line {joint.sourceline} has no name")
        if name in joints:
            raise URDFError(f"{path}: joint {name!r} is defined twice")
        joints[name] = joint
    return joints


def _validated_origins(
    origins: Mapping[str, Any], joints: Mapping[str, etree._Element]
) -> dict[str, _OriginText]:
    """Check ``origins`` and format each new origin as URDF text."""
    if not isinstance(origins, Mapping):
        raise InvalidArgument(
            "origins", f"expected a mapping joint name -> origin, got {origins!r}"
        )
    texts = {}
    for name, value in origins.items():
        if name not in joints:
            raise JointNotFound(name, joints)
        texts[name] = _origin_text(value, f"origins[{name!r}]")
    return texts


def _origin_text(value: Any, argument: str) -> _OriginText:
    """URDF text of one value of ``origins``: xyz, (xyz, rpy) or a 4x4 rigid transform."""
    if isinstance(value, pin.SE3):
        value = value.homogeneous
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"{_EXPECTED_ORIGIN}, got {value!r}") from error
    if array.shape == (3,):
        return _OriginText(_format(_vector(array, argument, "[m]")), None)
    if array.shape == (2, 3):
        xyz = _vector(array[0], f"{argument} xyz", "[m]")
        rpy = _vector(array[1], f"{argument} rpy", "[rad]")
        return _OriginText(_format(xyz), _format(rpy))
    if array.shape == (4, 4):
        matrix = _rigid_transform(array, argument)
        return _OriginText(_format(matrix[:3, 3]), _format(pin.rpy.matrixToRpy(matrix[:3, :3])))
    raise InvalidArgument(argument, f"{_EXPECTED_ORIGIN}, got shape {array.shape}")


def _vector(value: Any, argument: str, unit: str) -> np.ndarray:
    """``value`` as 3 finite floats, or InvalidArgument."""
    try:
        vector = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"expected 3 floats in {unit}, got {value!r}") from error
    if vector.shape != (3,):
        raise InvalidArgument(argument, f"expected 3 floats in {unit}, got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise InvalidArgument(argument, f"expected finite values, got {vector.tolist()}")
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


def _format(vector: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in vector)


def _parse_vector(text: str | None, what: str) -> np.ndarray:
    if text is None:
        return np.zeros(3)
    try:
        vector = np.array([float(token) for token in text.split()])
    except ValueError as error:
        raise URDFError(f"{what}: {text!r} is not 3 numbers") from error
    if vector.shape != (3,):
        raise URDFError(f"{what}: {text!r} is not 3 numbers")
    return vector


def _validated_world_link(
    world_link: str | None,
    base_xyz: npt.ArrayLike | None,
    base_rpy: npt.ArrayLike | None,
    root: etree._Element,
    joints: Mapping[str, etree._Element],
    path: Path,
) -> _WorldLink | None:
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
    origin = _OriginText(
        _format(_vector(base_xyz, "base_xyz", "[m]")),
        _format(_vector(base_rpy, "base_rpy", "[rad]")),
    )
    return _WorldLink(world_link, joint, roots[0], origin)


def _set_origin(joint: etree._Element, text: _OriginText) -> None:
    """Edit the lxml tree: set the origin's attributes, or insert ``<origin>`` as first child."""
    origin = joint.find("origin")
    if origin is not None:
        origin.set("xyz", text.xyz)
        if text.rpy is not None:
            origin.set("rpy", text.rpy)
        return
    origin = etree.Element("origin", {"xyz": text.xyz, "rpy": text.rpy or "0 0 0"})
    origin.tail = joint.text
    joint.insert(0, origin)


def _world_layout(root: etree._Element) -> tuple[str, str]:
    """Indentation of ``<robot>``'s children and of their children, from the source."""
    leading = root.text or ""
    indent = leading.rsplit("\n", 1)[1] if "\n" in leading and not leading.strip() else "  "
    return indent, indent + (indent or "  ")


def _world_lines(world: _WorldLink) -> list[str]:
    """The inserted markup, one line per item (line breaks and indentation excluded)."""
    return [
        f"<link name={_quoted(world.link)}/>",
        f'<joint name={_quoted(world.joint)} type="fixed">',
        f'<origin xyz="{world.origin.xyz}" rpy="{world.origin.rpy}"/>',
        f"<parent link={_quoted(world.link)}/>",
        f"<child link={_quoted(world.root)}/>",
        "</joint>",
    ]


def _world_text(world: _WorldLink, root: etree._Element, newline: str) -> str:
    indent, inner = _world_layout(root)
    lines = _world_lines(world)
    prefixes = [indent, indent, inner, inner, inner, indent]
    return "".join(newline + prefix + line for prefix, line in zip(prefixes, lines, strict=True))


def _insert_world_link(root: etree._Element, world: _WorldLink) -> None:
    """Edit the lxml tree as :func:`_world_text` edits the source text."""
    indent, inner = _world_layout(root)
    link = etree.Element("link", {"name": world.link})
    joint = etree.Element("joint", {"name": world.joint, "type": "fixed"})
    attributes = {"xyz": world.origin.xyz, "rpy": world.origin.rpy or "0 0 0"}
    children = [
        etree.SubElement(joint, "origin", attributes),
        etree.SubElement(joint, "parent", {"link": world.link}),
        etree.SubElement(joint, "child", {"link": world.root}),
    ]
    joint.text = "\n" + inner
    for child in children:
        child.tail = "\n" + inner
    children[-1].tail = "\n" + indent
    link.tail = "\n" + indent
    joint.tail = root.text
    root.text = "\n" + indent
    root.insert(0, link)
    root.insert(1, joint)


def _quoted(value: str) -> str:
    """``value`` as a double-quoted XML attribute value."""
    escaped = value.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;")
    return f'"{escaped}"'


def _splice(
    raw: bytes,
    tree: etree._ElementTree,
    joints: Mapping[str, etree._Element],
    texts: Mapping[str, _OriginText],
    world: _WorldLink | None = None,
) -> bytes | None:
    """Edit the source text; None where it cannot be matched reliably to the tree."""
    bom = codecs.BOM_UTF8 if raw.startswith(codecs.BOM_UTF8) else b""
    encoding = tree.docinfo.encoding or "UTF-8"
    if tree.docinfo.internalDTD is not None:
        return None
    try:
        text = raw[len(bom) :].decode(encoding)
    except (LookupError, UnicodeDecodeError):
        return None
    masked = _UNPARSED.sub(lambda match: " " * len(match.group()), text)
    starts = list(_JOINT_START.finditer(masked))
    every_joint = list(tree.getroot().iter("joint"))
    if len(starts) != len(every_joint):
        return None
    edits: list[tuple[int, int, str]] = []
    for name, origin in texts.items():
        joint_edits = _joint_edits(
            masked, starts, every_joint.index(joints[name]), joints[name], origin
        )
        if joint_edits is None:
            return None
        edits.extend(joint_edits)
    if world is not None:
        robot = _ROBOT_START.search(masked)
        if robot is None or robot.group(1) == "/":
            return None
        newline = "\r\n" if "\r\n" in text else "\n"
        edits.append((robot.end(), robot.end(), _world_text(world, tree.getroot(), newline)))
    for begin, end, replacement in sorted(edits, reverse=True):
        text = text[:begin] + replacement + text[end:]
    try:
        return bom + text.encode(encoding)
    except UnicodeEncodeError:
        return None


def _joint_edits(
    masked: str,
    starts: list[re.Match[str]],
    index: int,
    joint: etree._Element,
    origin: _OriginText,
) -> list[tuple[int, int, str]] | None:
    """The (begin, end, replacement) splices for one joint, on the masked source text."""
    start = starts[index]
    if start.group(1) == "/":
        return None
    close = _JOINT_END.search(masked, start.end())
    if close is None or (index + 1 < len(starts) and starts[index + 1].start() < close.start()):
        return None
    tags = list(_ORIGIN_TAG.finditer(masked, start.end(), close.start()))
    if len(tags) != len(joint.findall(".//origin")):
        return None
    if joint.find("origin") is None:
        indent = re.match(r"\s*", masked[start.end() :]).group()  # type: ignore[union-attr]
        rpy = origin.rpy or "0 0 0"
        return [(start.end(), start.end(), f'{indent}<origin xyz="{origin.xyz}" rpy="{rpy}"/>')]
    if len(tags) != 1:
        return None
    tag = tags[0]
    edits, missing = [], []
    for name, value in (("xyz", origin.xyz), ("rpy", origin.rpy)):
        if value is None:
            continue
        attribute = _ORIGIN_ATTRIBUTE[name].search(masked, tag.start(), tag.end())
        if attribute is None:
            missing.append((name, value))
        else:
            edits.append((attribute.start(3), attribute.end(3), value))
    if missing:
        quote = re.search(r"=\s*([\"'])", masked[tag.start() : tag.end()])
        mark = quote.group(1) if quote else '"'
        after_name = tag.start() + len("<origin")
        inserted = "".join(f" {name}={mark}{value}{mark}" for name, value in missing)
        edits.append((after_name, after_name, inserted))
    return edits


def _same_document(data: bytes, tree: etree._ElementTree) -> bool:
    try:
        spliced = _parse(data, Path("<spliced>"))
    except URDFError:
        return False
    return etree.tostring(spliced, method="c14n") == etree.tostring(tree, method="c14n")


def _serialise(tree: etree._ElementTree) -> bytes:
    encoding = tree.docinfo.encoding or "UTF-8"
    return etree.tostring(tree, xml_declaration=True, encoding=encoding) + b"\n"
