"""The ``frames.json`` file: where the measurement frame and the measured marker are.

A full geometric calibration identifies, besides the arm's joint origins, two poses that are not
part of the URDF: the pose of the URDF root link in the tracker's (measurement) frame, and the
position of the measured marker on the tool. They are written next to the calibrated URDF as::

    {
      "base": {"xyz": [x, y, z], "rpy": [roll, pitch, yaw]},
      "marker": {"frame": "<frame name>", "xyz": [x, y, z]}
    }

* ``base``: pose of the URDF root link in the measurement frame, i.e. the transform
  ``[R, xyz; 0, 1]`` mapping root-link coordinates to measurement coordinates; ``xyz`` in [m],
  ``rpy`` in [rad] with the URDF convention ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (the same
  numbers as the ``<origin>`` of the fixed joint that
  :func:`adaptkin.calibration.urdf_export.add_world_link` writes). It is the root of the URDF
  written beside it: a URDF rooted at the tracker link (``identify --world-link``) has the
  identity here.
* ``marker``: the measured point, ``xyz`` in [m] in the task frame ``frame`` (a link or frame of
  the URDF).

Floats are written by :mod:`json` with ``repr`` precision, so reading the file gives back the
same floats. The schema is exact: other keys, missing keys, non-numbers and non-finite numbers are
errors.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from adaptkin.exceptions import InvalidArgument, LogFormatError

__all__ = ["Frames", "read_frames", "write_frames"]

_SCHEMA = (
    '{"base": {"xyz": [x, y, z], "rpy": [r, p, y]}, "marker": {"frame": name, "xyz": [x, y, z]}}'
)


@dataclass(frozen=True)
class Frames:
    """The contents of a ``frames.json``.

    Attributes:
        base_xyz: Translation [m] of the URDF root link in the measurement frame, shape (3,).
        base_rpy: Rotation (roll, pitch, yaw) [rad] of the URDF root link in the measurement
            frame, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, shape (3,).
        marker_frame: Name of the task frame that carries the marker.
        marker_xyz: Position [m] of the marker in ``marker_frame``, shape (3,).
    """

    base_xyz: np.ndarray
    base_rpy: np.ndarray
    marker_frame: str
    marker_xyz: np.ndarray


def write_frames(
    path: str | Path,
    base_xyz: npt.ArrayLike,
    base_rpy: npt.ArrayLike,
    marker_frame: str,
    marker_xyz: npt.ArrayLike,
) -> Path:
    """Write a ``frames.json`` (parent directories created).

    Args:
        path: File to write.
        base_xyz: Translation [m] of the URDF root link in the measurement frame.
        base_rpy: Rotation (roll, pitch, yaw) [rad] of the URDF root link in the measurement
            frame.
        marker_frame: Name of the task frame carrying the marker.
        marker_xyz: Position [m] of the marker in ``marker_frame``.

    Returns:
        The path written, ``Path(path)``.

    Raises:
        InvalidArgument: A vector is not 3 finite floats, or ``marker_frame`` is not a non-empty
            string.
    """
    if not isinstance(marker_frame, str) or not marker_frame:
        raise InvalidArgument(
            "marker_frame", f"expected a non-empty frame name, got {marker_frame!r}"
        )
    content = {
        "base": {
            "xyz": _vector_argument(base_xyz, "base_xyz", "[m]"),
            "rpy": _vector_argument(base_rpy, "base_rpy", "[rad]"),
        },
        "marker": {"frame": marker_frame, "xyz": _vector_argument(marker_xyz, "marker_xyz", "[m]")},
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(content, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path


def read_frames(path: str | Path) -> Frames:
    """Read a ``frames.json`` written by :func:`write_frames` (or by hand, to the same schema).

    Args:
        path: The file.

    Returns:
        Its contents, the vectors as float arrays of shape (3,).

    Raises:
        LogFormatError: The file is missing or unreadable, is not JSON, or does not follow the
            schema; ``problems`` lists every defect found, each naming the key.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise LogFormatError(str(path), [f"cannot read frames file: {error}"]) from error
    try:
        content = json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, ValueError) as error:
        raise LogFormatError(str(path), [f"not JSON: {error}"]) from error
    problems: list[str] = []
    base = _section(content, "base", ("xyz", "rpy"), problems)
    marker = _section(content, "marker", ("frame", "xyz"), problems)
    base_xyz = _vector_entry(base, "base.xyz", problems)
    base_rpy = _vector_entry(base, "base.rpy", problems)
    marker_xyz = _vector_entry(marker, "marker.xyz", problems)
    frame = marker.get("frame") if marker is not None else None
    if marker is not None and "frame" in marker and (not isinstance(frame, str) or not frame):
        problems.append(f"marker.frame: expected a non-empty string, got {frame!r}")
    if problems:
        raise LogFormatError(str(path), problems)
    assert base_xyz is not None and base_rpy is not None and marker_xyz is not None
    return Frames(base_xyz, base_rpy, str(frame), marker_xyz)


def _vector_argument(value: npt.ArrayLike, argument: str, unit: str) -> list[float]:
    try:
        vector = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InvalidArgument(argument, f"expected 3 floats in {unit}, got {value!r}") from error
    if vector.shape != (3,):
        raise InvalidArgument(argument, f"expected 3 floats in {unit}, got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise InvalidArgument(argument, f"expected finite values, got {vector.tolist()}")
    return [float(v) for v in vector]


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a finite number")


def _section(
    content: Any, key: str, fields: tuple[str, ...], problems: list[str]
) -> dict[str, Any] | None:
    """``content[key]`` if it is an object with exactly ``fields``; problems appended."""
    if not isinstance(content, dict):
        if key == "base":  # report once
            problems.append(f"expected a JSON object {_SCHEMA}, got {type(content).__name__}")
        return None
    if key == "base":
        unknown = sorted(set(content) - {"base", "marker"})
        if unknown:
            problems.append(f"unknown keys {unknown}; expected exactly 'base' and 'marker'")
    if key not in content:
        problems.append(f"missing key {key!r}")
        return None
    section = content[key]
    if not isinstance(section, dict):
        problems.append(f"{key}: expected an object with keys {list(fields)}, got {section!r}")
        return None
    missing = [field for field in fields if field not in section]
    unknown = sorted(set(section) - set(fields))
    if missing:
        problems.append(f"{key}: missing keys {missing}")
    if unknown:
        problems.append(f"{key}: unknown keys {unknown}; expected exactly {list(fields)}")
    return section


def _vector_entry(
    section: dict[str, Any] | None, name: str, problems: list[str]
) -> np.ndarray | None:
    """``section[field]`` as 3 finite floats, ``name`` being ``"<section>.<field>"``."""
    field = name.split(".")[1]
    if section is None or field not in section:
        return None
    value = section[field]
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        problems.append(f"{name}: expected a list of 3 numbers, got {value!r}")
        return None
    if not all(math.isfinite(v) for v in value):
        problems.append(f"{name}: expected finite numbers, got {value!r}")
        return None
    return np.array(value, dtype=float)
