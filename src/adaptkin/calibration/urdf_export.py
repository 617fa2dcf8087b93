"""Write a URDF whose joint origins carry calibrated translations, keeping everything else.

The calibrated file must differ from its source only in the numbers that changed: meshes and
their ``package://`` URIs, limits, ``<mimic>``, ``<transmission>``, ``<gazebo>``,
``<calibration>``, ``<safety_controller>``, comments and the ``rpy`` of every origin are kept.
yourdfpy's writer drops the tags it does not model, so it is not used.

The source is parsed with lxml, which finds the joints and validates the request, and the edit is
made twice: on the lxml tree, and as a splice of the source text that replaces only the ``xyz``
attribute values (or inserts the missing ``<origin>`` elements). The splice keeps the file
byte-for-byte elsewhere: quotes, line endings, the XML declaration, ``<tag />`` spacing. It is
written only if it parses to the same canonical XML (C14N) as the edited tree; otherwise (a
document the splice cannot follow, e.g. one with an internal DTD) the edited tree is serialised by
lxml, which keeps every element, attribute and comment but not the source's formatting.

Only the top-level ``<joint>`` children of ``<robot>`` are joints: the ``<joint>`` elements inside
``<transmission>`` are references and are never touched.
"""

from __future__ import annotations

import codecs
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from lxml import etree

from adaptkin.exceptions import InvalidArgument, JointNotFound, URDFError

__all__ = ["calibrated_urdf_bytes", "read_joint_origins", "write_calibrated_urdf"]

_ATTRIBUTES = r"(?:\s+[^\s=/>]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*\s*"
_JOINT_START = re.compile(r"<joint(?=[\s/>])" + _ATTRIBUTES + r"(/?)>")
_JOINT_END = re.compile(r"</joint\s*>")
_ORIGIN_TAG = re.compile(r"<origin(?=[\s/>])" + _ATTRIBUTES + r"/?>")
_XYZ_ATTRIBUTE = re.compile(r"(\sxyz\s*=\s*)([\"'])(.*?)\2", re.DOTALL)
_UNPARSED = re.compile(r"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>", re.DOTALL)


def write_calibrated_urdf(
    source: str | Path,
    destination: str | Path,
    origins: Mapping[str, Sequence[float]],
) -> Path:
    """Copy a URDF, replacing the translation of some joint origins.

    For each joint ``name`` of ``origins``, the ``xyz`` attribute of the joint's ``<origin>`` is
    set to ``origins[name]``, written with ``repr`` precision so that reading it back gives the
    same floats. A joint without ``<origin>`` gets ``<origin xyz="..." rpy="0 0 0"/>``. The
    ``rpy`` of existing origins and everything else in the file are kept. The bytes written are
    :func:`calibrated_urdf_bytes`.

    Args:
        source: URDF file to read.
        destination: File to write; may be ``source`` itself.
        origins: Joint name -> new origin translation ``(x, y, z)`` in [m], expressed in the
            parent link frame, as in the URDF ``<origin xyz>``.

    Returns:
        The path written, ``Path(destination)``.

    Raises:
        JointNotFound: A name of ``origins`` is not a joint of the URDF; lists the joints.
        InvalidArgument: ``origins`` is not a mapping, or a value is not 3 finite floats.
        URDFError: ``source`` cannot be read or parsed, or ``destination`` cannot be written.
    """
    source, destination = Path(source), Path(destination)
    spliced = calibrated_urdf_bytes(source, origins)
    try:
        destination.write_bytes(spliced)
    except OSError as error:
        raise URDFError(f"cannot write {destination}: {error}") from error
    return destination


def calibrated_urdf_bytes(source: str | Path, origins: Mapping[str, Sequence[float]]) -> bytes:
    """The content of the calibrated copy of ``source`` (:func:`write_calibrated_urdf`), unwritten.

    Args:
        source: URDF file to read.
        origins: Joint name -> new origin translation ``(x, y, z)`` [m] in the parent link frame.

    Returns:
        The file's bytes, in the source's encoding (BOM and XML declaration kept).

    Raises:
        JointNotFound: A name of ``origins`` is not a joint of the URDF; lists the joints.
        InvalidArgument: ``origins`` is not a mapping, or a value is not 3 finite floats.
        URDFError: ``source`` cannot be read or parsed.
    """
    source = Path(source)
    raw = _read_bytes(source)
    tree = _parse(raw, source)
    joints = _top_level_joints(tree.getroot(), source)
    xyz_texts = _validated_origins(origins, joints)
    spliced = _splice(raw, tree, joints, xyz_texts)
    for name, xyz in xyz_texts.items():
        _set_origin_xyz(joints[name], xyz)
    if spliced is None or not _same_document(spliced, tree):
        spliced = _serialise(tree)
    return spliced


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
    origins: Mapping[str, Sequence[float]], joints: Mapping[str, etree._Element]
) -> dict[str, str]:
    """Check ``origins`` and format each translation as URDF text."""
    if not isinstance(origins, Mapping):
        raise InvalidArgument("origins", f"expected a mapping joint name -> xyz, got {origins!r}")
    texts = {}
    for name, value in origins.items():
        if name not in joints:
            raise JointNotFound(name, joints)
        texts[name] = _format_xyz(value, f"origins[{name!r}]")
    return texts


def _format_xyz(value: Sequence[float], argument: str) -> str:
    try:
        xyz = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"expected 3 floats in [m], got {value!r}") from error
    if xyz.shape != (3,):
        raise InvalidArgument(argument, f"expected 3 floats in [m], got shape {xyz.shape}")
    if not np.all(np.isfinite(xyz)):
        raise InvalidArgument(argument, f"expected finite values, got {xyz.tolist()}")
    return " ".join(repr(float(v)) for v in xyz)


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


def _set_origin_xyz(joint: etree._Element, xyz: str) -> None:
    """Edit the lxml tree: set ``xyz`` or insert ``<origin>`` as the joint's first child."""
    origin = joint.find("origin")
    if origin is not None:
        origin.set("xyz", xyz)
        return
    origin = etree.Element("origin", {"xyz": xyz, "rpy": "0 0 0"})
    origin.tail = joint.text
    joint.insert(0, origin)


def _splice(
    raw: bytes,
    tree: etree._ElementTree,
    joints: Mapping[str, etree._Element],
    xyz_texts: Mapping[str, str],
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
    for name, xyz in xyz_texts.items():
        edit = _joint_edit(masked, starts, every_joint.index(joints[name]), joints[name], xyz)
        if edit is None:
            return None
        edits.append(edit)
    for begin, end, replacement in sorted(edits, reverse=True):
        text = text[:begin] + replacement + text[end:]
    try:
        return bom + text.encode(encoding)
    except UnicodeEncodeError:
        return None


def _joint_edit(
    masked: str, starts: list[re.Match[str]], index: int, joint: etree._Element, xyz: str
) -> tuple[int, int, str] | None:
    """The (begin, end, replacement) splice for one joint, on the masked source text."""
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
        return start.end(), start.end(), f'{indent}<origin xyz="{xyz}" rpy="0 0 0"/>'
    if len(tags) != 1:
        return None
    tag = tags[0]
    attribute = _XYZ_ATTRIBUTE.search(masked, tag.start(), tag.end())
    if attribute is None:
        quote = re.search(r"=\s*([\"'])", masked[tag.start() : tag.end()])
        mark = quote.group(1) if quote else '"'
        after_name = tag.start() + len("<origin")
        return after_name, after_name, f" xyz={mark}{xyz}{mark}"
    return attribute.start(3), attribute.end(3), xyz


def _same_document(data: bytes, tree: etree._ElementTree) -> bool:
    try:
        spliced = _parse(data, Path("<spliced>"))
    except URDFError:
        return False
    return etree.tostring(spliced, method="c14n") == etree.tostring(tree, method="c14n")


def _serialise(tree: etree._ElementTree) -> bytes:
    encoding = tree.docinfo.encoding or "UTF-8"
    return etree.tostring(tree, xml_declaration=True, encoding=encoding) + b"\n"
