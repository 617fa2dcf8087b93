"""The frames.json file: exact floats, exact schema, errors naming the problem."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from adaptkin.calibration.frames_file import Frames, read_frames, write_frames
from adaptkin.exceptions import InvalidArgument, LogFormatError

BASE_XYZ = (0.1 + 0.2, -1e-17, 1234.5678901234567)
BASE_RPY = (-0.0, np.pi / 3, -3.141592653589793)
MARKER_XYZ = (5e-324, 0.012345678901234567, -0.1)


def write(tmp_path: Path) -> Path:
    return write_frames(tmp_path / "out" / "frames.json", BASE_XYZ, BASE_RPY, "tool0", MARKER_XYZ)


def test_round_trip_gives_the_same_floats(tmp_path: Path) -> None:
    frames = read_frames(write(tmp_path))
    assert isinstance(frames, Frames)
    assert frames.marker_frame == "tool0"
    for read, written in (
        (frames.base_xyz, BASE_XYZ),
        (frames.base_rpy, BASE_RPY),
        (frames.marker_xyz, MARKER_XYZ),
    ):
        assert read.shape == (3,) and read.dtype == float
        np.testing.assert_array_equal(read, written)
        assert [float(v).hex() for v in read] == [float(v).hex() for v in written]
    assert np.signbit(frames.base_rpy[0])


def test_random_floats_round_trip_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        values = rng.normal(size=9) * 10.0 ** rng.integers(-12, 6, 9)
        path = write_frames(tmp_path / "f.json", values[:3], values[3:6], "tool", values[6:])
        frames = read_frames(path)
        read = np.concatenate([frames.base_xyz, frames.base_rpy, frames.marker_xyz])
        np.testing.assert_array_equal(read, values)


def test_file_has_exactly_the_schema(tmp_path: Path) -> None:
    content = json.loads(write(tmp_path).read_text())
    assert content == {
        "base": {"xyz": list(BASE_XYZ), "rpy": list(BASE_RPY)},
        "marker": {"frame": "tool0", "xyz": list(MARKER_XYZ)},
    }


def test_hand_written_file_with_integers_is_read(tmp_path: Path) -> None:
    path = tmp_path / "frames.json"
    path.write_text(
        '{"marker": {"xyz": [0, 0, 0.1], "frame": "ee_link"},'
        ' "base": {"rpy": [0, 0, 1.5], "xyz": [1, 2, 3]}}'
    )
    frames = read_frames(path)
    np.testing.assert_array_equal(frames.base_xyz, [1.0, 2.0, 3.0])
    assert frames.base_xyz.dtype == float
    assert frames.marker_frame == "ee_link"


VALID = {"base": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}, "marker": {"frame": "t", "xyz": [0, 0, 0]}}


def changed(section: str | None, key: str, value: object) -> dict:
    content = json.loads(json.dumps(VALID))
    target = content if section is None else content[section]
    if value is KeyError:
        del target[key]
    else:
        target[key] = value
    return content


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ("[1, 2, 3]", "expected a JSON object"),
        ("{", "not JSON"),
        ("", "not JSON"),
        ('{"base": {"xyz": [NaN, 0, 0], "rpy": [0, 0, 0]}}', "NaN is not a finite number"),
        (json.dumps(VALID).replace("[0, 0, 0]", "[0, 0, 1e999]", 1), "base.xyz: expected finite"),
        (changed(None, "base", KeyError), "missing key 'base'"),
        (changed(None, "marker", KeyError), "missing key 'marker'"),
        (changed(None, "extra", 1), "unknown keys ['extra']"),
        (changed(None, "base", [1, 2, 3]), "base: expected an object"),
        (changed("base", "rpy", KeyError), "base: missing keys ['rpy']"),
        (changed("base", "quaternion", [0, 0, 0, 1]), "base: unknown keys ['quaternion']"),
        (changed("base", "xyz", [0, 0]), "base.xyz: expected a list of 3 numbers"),
        (changed("base", "rpy", [0, "0", 0]), "base.rpy: expected a list of 3 numbers"),
        (changed("base", "rpy", [0, True, 0]), "base.rpy: expected a list of 3 numbers"),
        (changed("marker", "xyz", {"x": 0}), "marker.xyz: expected a list of 3 numbers"),
        (changed("marker", "frame", KeyError), "marker: missing keys ['frame']"),
        (changed("marker", "frame", ""), "marker.frame: expected a non-empty string"),
        (changed("marker", "frame", 3), "marker.frame: expected a non-empty string"),
    ],
)
def test_malformed_file_raises_log_format_error_naming_the_problem(
    tmp_path: Path, content: object, problem: str
) -> None:
    path = tmp_path / "frames.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(LogFormatError) as caught:
        read_frames(path)
    assert caught.value.path == str(path)
    assert any(problem in line for line in caught.value.problems), caught.value.problems


def test_every_problem_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "frames.json"
    path.write_text(json.dumps({"base": {"xyz": [0, 0]}, "marker": {"frame": 1, "xyz": [0, 0, 0]}}))
    with pytest.raises(LogFormatError) as caught:
        read_frames(path)
    assert len(caught.value.problems) == 3  # base.rpy missing, base.xyz short, marker.frame


def test_missing_file_raises_log_format_error(tmp_path: Path) -> None:
    with pytest.raises(LogFormatError, match="cannot read"):
        read_frames(tmp_path / "nowhere.json")


@pytest.mark.parametrize(
    ("arguments", "argument"),
    [
        (((0, 0), BASE_RPY, "t", MARKER_XYZ), "base_xyz"),
        ((BASE_XYZ, (0, np.nan, 0), "t", MARKER_XYZ), "base_rpy"),
        ((BASE_XYZ, BASE_RPY, "t", (0, 0, np.inf)), "marker_xyz"),
        ((BASE_XYZ, BASE_RPY, "t", "abc"), "marker_xyz"),
        ((BASE_XYZ, BASE_RPY, "", MARKER_XYZ), "marker_frame"),
        ((BASE_XYZ, BASE_RPY, None, MARKER_XYZ), "marker_frame"),
    ],
)
def test_bad_arguments_raise_invalid_argument(
    tmp_path: Path, arguments: tuple, argument: str
) -> None:
    with pytest.raises(InvalidArgument) as caught:
        write_frames(tmp_path / "frames.json", *arguments)
    assert caught.value.argument == argument
    assert not (tmp_path / "frames.json").exists()
