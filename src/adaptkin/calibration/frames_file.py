"""The ``frames.json`` file: where the measurement frame and the measured marker are.

A full geometric calibration identifies, besides the arm's joint origins, two poses that are not
part of the URDF: the pose of the URDF root link in the tracker's (measurement) frame, and the
position of the measured marker on the tool. They are written next to the calibrated URDF as::

    {
      "base": {"xyz": [x, y, z], "rpy": [roll, pitch, yaw]},
      "marker": {"frame": "<frame name>", "xyz": [x, y, z]},
      "compliance": {"rad_per_Nm": {"<joint>": c, ...},
                     "torques_urdf": "<file name>", "torques_urdf_sha256": "<hex>"}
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
* ``compliance`` (only when the calibration fitted gravity compliances): per revolute joint, its
  compliance ``c`` [rad/Nm], ``q_true = q_measured + c tau_g(q_measured)`` with ``tau_g`` the
  joint's gravity torque on the URDF the calibration started from (:mod:`adaptkin.model.
  compliance`), that URDF's file name and sha256 beside them; not a URDF quantity, so the URDF
  beside it predicts the measurements only with these (exactly with that URDF's torques, to
  second order with its own).

Floats are written by :mod:`json` with ``repr`` precision, so reading the file gives back the
same floats. The schema is exact: other keys, missing keys, non-numbers and non-finite numbers are
errors (``compliance`` is the one optional key).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from dataclasses import field as default_field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from adaptkin.exceptions import InvalidArgument, LogFormatError

__all__ = ["Frames", "file_sha256", "read_frames", "write_frames"]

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
        compliance: Gravity compliance [rad/Nm] by joint name (empty: none fitted).
        torques_urdf: File name of the URDF whose gravity torques the compliances refer to.
        torques_urdf_sha256: Its sha256 (hex), to recognise it.
    """

    base_xyz: np.ndarray
    base_rpy: np.ndarray
    marker_frame: str
    marker_xyz: np.ndarray
    compliance: dict[str, float] = default_field(default_factory=dict)
    torques_urdf: str | None = None
    torques_urdf_sha256: str | None = None


def write_frames(
    path: str | Path,
    base_xyz: npt.ArrayLike,
    base_rpy: npt.ArrayLike,
    marker_frame: str,
    marker_xyz: npt.ArrayLike,
    compliance: Mapping[str, float] | None = None,
    torques_urdf: str | Path | None = None,
) -> Path:
    """Write a ``frames.json`` (parent directories created).

    Args:
        path: File to write.
        base_xyz: Translation [m] of the URDF root link in the measurement frame.
        base_rpy: Rotation (roll, pitch, yaw) [rad] of the URDF root link in the measurement
            frame.
        marker_frame: Name of the task frame carrying the marker.
        marker_xyz: Position [m] of the marker in ``marker_frame``.
        compliance: Gravity compliances [rad/Nm] by joint (None or empty: no such key).
        torques_urdf: With ``compliance``, the URDF file whose gravity torques they refer to
            (its name and sha256 are written).

    Returns:
        The path written, ``Path(path)``.

    Raises:
        InvalidArgument: A vector is not 3 finite floats, ``marker_frame`` is not a non-empty
            string, or a compliance is not finite.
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
    if compliance:
        bad = {j: c for j, c in compliance.items() if not math.isfinite(float(c))}
        if bad:
            raise InvalidArgument("compliance", f"expected finite values [rad/Nm], got {bad}")
        if torques_urdf is None:
            raise InvalidArgument("torques_urdf", "compliances need the URDF of their torques")
        source = Path(torques_urdf)
        content["compliance"] = {
            "rad_per_Nm": {str(j): float(c) for j, c in compliance.items()},
            "torques_urdf": source.name,
            "torques_urdf_sha256": file_sha256(source),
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
    compliance, torques = _compliance_entry(content, problems)
    frame = marker.get("frame") if marker is not None else None
    if marker is not None and "frame" in marker and (not isinstance(frame, str) or not frame):
        problems.append(f"marker.frame: expected a non-empty string, got {frame!r}")
    if problems:
        raise LogFormatError(str(path), problems)
    assert base_xyz is not None and base_rpy is not None and marker_xyz is not None
    return Frames(base_xyz, base_rpy, str(frame), marker_xyz, compliance, *torques)


def file_sha256(path: str | Path) -> str:
    """The sha256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _compliance_entry(
    content: Any, problems: list[str]
) -> tuple[dict[str, float], tuple[str | None, str | None]]:
    """The optional ``compliance`` object: joint name -> finite number [rad/Nm], and the file
    name and sha256 of the URDF of their torques."""
    if not isinstance(content, dict) or "compliance" not in content:
        return {}, (None, None)
    value = content["compliance"]
    fields = {"rad_per_Nm", "torques_urdf", "torques_urdf_sha256"}
    values = value.get("rad_per_Nm") if isinstance(value, dict) else None
    if (
        not isinstance(value, dict)
        or set(value) != fields
        or not isinstance(values, dict)
        or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in values.values())
        or not all(isinstance(value[k], str) for k in ("torques_urdf", "torques_urdf_sha256"))
    ):
        problems.append(
            "compliance: expected {'rad_per_Nm': {joint name: number}, 'torques_urdf': file "
            f"name, 'torques_urdf_sha256': hex}}, got {value!r}"
        )
        return {}, (None, None)
    return {str(j): float(c) for j, c in values.items()}, (
        value["torques_urdf"],
        value["torques_urdf_sha256"],
    )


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
        unknown = sorted(set(content) - {"base", "marker", "compliance"})
        if unknown:
            problems.append(
                f"unknown keys {unknown}; expected 'base', 'marker' and optionally 'compliance'"
            )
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
