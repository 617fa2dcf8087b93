"""Editing a URDF's text in place: new joint origins and a world link, every other byte kept.

The source is parsed with lxml (:func:`parse`), which finds the joints and lets the caller
validate the request, and the edit is made twice (:func:`edited_bytes`): on the lxml tree, and as
a splice of the source text (:func:`splice`) that replaces only the ``xyz`` (and, for a full
origin, ``rpy``) attribute values of the patched joints' ``<origin>``, or inserts the missing
attributes, ``<origin>`` elements (as a joint's first child, ``rpy="0 0 0"`` if only ``xyz`` is
given) and the world link and joint (at the top of ``<robot>``).

What is kept byte for byte: everything else, i.e. quotes, line endings, the XML declaration and
encoding, a UTF-8 byte order mark, ``<tag />`` spacing, comments, meshes and their ``package://``
URIs, limits, ``<mimic>``, ``<transmission>``, ``<gazebo>``, ``<calibration>``,
``<safety_controller>`` and the origins of the other joints. Inserted markup follows the source's
indentation and line endings. The splice is written only if it parses to the same canonical XML
(C14N) as the edited tree; otherwise (a document the splice cannot follow, e.g. one with an
internal DTD) the edited tree is serialised by lxml, which keeps every element, attribute and
comment but not the source's formatting. yourdfpy's writer drops the tags it does not model, so it
is not used.

Only the top-level ``<joint>`` children of ``<robot>`` are joints (:func:`top_level_joints`): the
``<joint>`` elements inside ``<transmission>`` are references and are never touched.

The values written are URDF text already (:class:`~adaptkin.calibration.urdf_origins.OriginText`,
from :mod:`adaptkin.calibration.urdf_origins`); nothing here knows frames or units.
"""

from __future__ import annotations

import codecs
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from adaptkin.calibration.urdf_origins import OriginText
from adaptkin.exceptions import URDFError

__all__ = [
    "WorldLink",
    "edited_bytes",
    "parse",
    "read_bytes",
    "splice",
    "top_level_joints",
]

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
class WorldLink:
    """The link and fixed joint to insert above the old root link.

    Attributes:
        link: Name of the new root link.
        joint: Name of the fixed joint, ``<link>_to_<root>``.
        root: Name of the old root link, the joint's child.
        origin: The joint's origin, the pose of ``root`` in ``link`` (``rpy`` None writes zeros).
    """

    link: str
    joint: str
    root: str
    origin: OriginText


def read_bytes(path: Path) -> bytes:
    """The bytes of ``path``, or URDFError."""
    try:
        return path.read_bytes()
    except OSError as error:
        raise URDFError(f"cannot read {path}: {error}") from error


def parse(raw: bytes, path: Path) -> etree._ElementTree:
    """``raw`` parsed (no entity resolution, no network), or URDFError naming ``path``.

    Raises:
        URDFError: ``raw`` is not well-formed XML or its root element is not ``<robot>``.
    """
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=True)
    try:
        root = etree.fromstring(raw, parser, base_url=str(path))
    except etree.XMLSyntaxError as error:
        raise URDFError(f"{path} is not well-formed XML: {error}") from error
    if root.tag != "robot":
        raise URDFError(f"{path}: root element is <{root.tag}>, not <robot>")
    return root.getroottree()


def top_level_joints(root: etree._Element, path: Path) -> dict[str, etree._Element]:
    """Joint name -> ``<joint>`` child of ``<robot>``, in document order.

    Raises:
        URDFError: A joint has no name, or a name is defined twice.
    """
    joints: dict[str, etree._Element] = {}
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name is None:
            raise URDFError(f"{path}: a <joint> on line {joint.sourceline} has no name")
        if name in joints:
            raise URDFError(f"{path}: joint {name!r} is defined twice")
        joints[name] = joint
    return joints


def edited_bytes(
    raw: bytes,
    tree: etree._ElementTree,
    joints: Mapping[str, etree._Element],
    texts: Mapping[str, OriginText],
    world: WorldLink | None,
) -> bytes:
    """The source with its new origins and world link, in the source's encoding.

    The splice of ``raw`` (:func:`splice`) if it is the same document (C14N) as the edited tree,
    else the edited tree serialised by lxml. ``tree`` is edited in place.

    Args:
        raw: The source's bytes, of which ``tree`` is the parse.
        tree: The parsed source.
        joints: Its top-level joints (:func:`top_level_joints`).
        texts: Joint name (a key of ``joints``) -> new origin.
        world: The world link to insert, or None.
    """
    spliced = splice(raw, tree, joints, texts, world)
    for name, text in texts.items():
        _set_origin(joints[name], text)
    if world is not None:
        _insert_world_link(tree.getroot(), world)
    if spliced is None or not _same_document(spliced, tree):
        spliced = _serialise(tree)
    return spliced


def splice(
    raw: bytes,
    tree: etree._ElementTree,
    joints: Mapping[str, etree._Element],
    texts: Mapping[str, OriginText],
    world: WorldLink | None = None,
) -> bytes | None:
    """Edit the source text; None where it cannot be matched reliably to the (unedited) tree."""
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
    origin: OriginText,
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


def _set_origin(joint: etree._Element, text: OriginText) -> None:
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


def _world_lines(world: WorldLink) -> list[str]:
    """The inserted markup, one line per item (line breaks and indentation excluded)."""
    return [
        f"<link name={_quoted(world.link)}/>",
        f'<joint name={_quoted(world.joint)} type="fixed">',
        f'<origin xyz="{world.origin.xyz}" rpy="{world.origin.rpy}"/>',
        f"<parent link={_quoted(world.link)}/>",
        f"<child link={_quoted(world.root)}/>",
        "</joint>",
    ]


def _world_text(world: WorldLink, root: etree._Element, newline: str) -> str:
    indent, inner = _world_layout(root)
    lines = _world_lines(world)
    prefixes = [indent, indent, inner, inner, inner, indent]
    return "".join(newline + prefix + line for prefix, line in zip(prefixes, lines, strict=True))


def _insert_world_link(root: etree._Element, world: WorldLink) -> None:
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


def _same_document(data: bytes, tree: etree._ElementTree) -> bool:
    """Whether ``data`` parses to the canonical XML (C14N) of ``tree``."""
    try:
        spliced = parse(data, Path("<spliced>"))
    except URDFError:
        return False
    return etree.tostring(spliced, method="c14n") == etree.tostring(tree, method="c14n")


def _serialise(tree: etree._ElementTree) -> bytes:
    """The fallback: ``tree`` written by lxml, with an XML declaration, in its encoding."""
    encoding = tree.docinfo.encoding or "UTF-8"
    return etree.tostring(tree, xml_declaration=True, encoding=encoding) + b"\n"
