"""The log reader's validation and messages, the writer's exact round trip, run.npz logs."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.exceptions import LogFormatError
from adaptkin.io.logs import MeasurementLog, read_log
from adaptkin.model.robot import Robot
from adaptkin.sim.presets import paper_experiment, robot_path

HEADER = "t,joint1,joint2,x,y"


def write(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def problems(path, **kwargs):
    with pytest.raises(LogFormatError) as info:
        read_log(path, **kwargs)
    assert info.value.path == str(path)
    return info.value.problems


def test_round_trip_is_exact_with_missing_measurements(tmp_path):
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.004, 0.006, 50))
    x = rng.normal(size=(50, 3))
    x[[3, 17]] = np.nan
    log = MeasurementLog(t, ("a", "b"), rng.normal(size=(50, 2)), ("x", "y", "z"), x)
    back = read_log(log.write(tmp_path / "l.csv"))
    assert back.joints == ("a", "b") and back.axes == ("x", "y", "z")
    assert np.array_equal(back.t, t) and np.array_equal(back.q, log.q)
    assert np.array_equal(back.x, x, equal_nan=True)
    assert list(np.flatnonzero(~back.measured)) == [3, 17]


def test_empty_measurement_cells_are_missing_not_errors(tmp_path):
    path = write(tmp_path, f"{HEADER}\n0,0.1,0.2,,\n0.01,0.1,0.2,0.5,nan\n0.02,0.1,0.2,0.5,0.6\n")
    log = read_log(path)
    assert list(log.measured) == [False, False, True]


def test_missing_and_unknown_columns_are_named(tmp_path):
    path = write(tmp_path, "t,joint1,elbow,x,y\n0,0,0,0,0\n1,0,0,0,0\n")
    found = problems(path, joints=("joint1", "joint2"))
    assert any("missing joint columns ['joint2']" in p for p in found)
    assert any("unknown columns ['elbow']" in p for p in found)
    robot = Robot.from_urdf(robot_path("planar_2link"))
    found = problems(path, robot=robot)
    assert any("unknown columns ['elbow']" in p and "joint2" in p for p in found)
    found = problems(write(tmp_path, "t,joint1,joint2,x\n0,0,0,0\n1,0,0,0\n", "b.csv"), axes="xy")
    assert any("missing measurement columns ['y']" in p for p in found)


def test_first_column_must_be_time(tmp_path):
    found = problems(write(tmp_path, "time,joint1,x\n0,0,0\n1,0,0\n"))
    assert any("first column must be 't'" in p for p in found)


def test_bad_rows_are_reported_with_their_line_numbers(tmp_path):
    text = "\n".join(
        [
            HEADER,
            "0.00,0.1,0.2,0.5,0.6",
            "0.01,nan,0.2,0.5,0.6",  # line 3: non-finite joint
            "0.02,0.1,,0.5,0.6",  # line 4: empty joint cell
            "0.01,0.1,0.2,0.5,0.6",  # line 5: time goes back
            "0.04,0.1,0.2,inf,0.6",  # line 6: infinite measurement
            "0.05,0.1,abc,0.5,0.6",  # line 7: not a number
            "0.06,0.1,0.2,0.5",  # line 8: short row
        ]
    )
    found = problems(write(tmp_path, text + "\n"))
    joined = "\n".join(found)
    assert "line 3: column 'joint1' is empty (or nan)" in joined
    assert "line 4: column 'joint2' is empty" in joined
    assert "line 5: time does not increase" in joined
    assert "line 6: column 'x' is not finite" in joined
    assert "line 7: column 'joint2' is not a number: 'abc'" in joined
    assert "line 8: 4 cells, the header has 5" in joined


def test_too_few_samples_and_empty_files(tmp_path):
    found = problems(write(tmp_path, f"{HEADER}\n0,0,0,0,0\n"), min_samples=10)
    assert any("1 samples; at least 10" in p for p in found)
    assert problems(write(tmp_path, "", "e.csv")) == [
        "empty file: expected a header row 't,<joints>,x,y,z'"
    ]
    assert problems(tmp_path / "nope.csv") == ["file not found"]


def test_long_problem_lists_are_summarised(tmp_path):
    rows = [HEADER] + [f"{k * 0.01},nan,0,0,0" for k in range(40)]
    found = problems(write(tmp_path, "\n".join(rows) + "\n"))
    assert len(found) == 21 and found[-1] == "... and 20 more problems"


def test_run_npz_reads_as_a_log(tmp_path):
    result = paper_experiment(duration=0.05).run()
    path = result.save(tmp_path / "run.npz")
    robot = Robot.from_urdf(robot_path("planar_2link"))
    log = read_log(path, robot=robot)
    assert log.joints == ("joint1", "joint2") and log.axes == ("x", "y")
    assert np.array_equal(log.x, result.x) and np.array_equal(log.t, result.t)
    assert np.array_equal(log.q, result.q)
    with pytest.raises(LogFormatError, match="missing"):
        read_log(path, robot=robot, joints=("joint3",))


def test_a_last_row_cut_mid_number_is_dropped_with_a_warning(tmp_path):
    from adaptkin.io.logs import LogWarning

    rows = [HEADER] + [f"{0.01 * k!r},0.1,{0.2 + k * 1e-3!r},0.5,0.6" for k in range(5)]
    whole = "\n".join(rows) + "\n"
    cut = whole + "0.05,0.1,0.2,0.5,0.6123"  # the recorder was killed in the middle of a number
    with pytest.warns(LogWarning, match=r"line 7 has no final newline.*0\.6123"):
        log = read_log(write(tmp_path, cut))
    assert len(log) == 5
    assert np.array_equal(log.x, read_log(write(tmp_path, whole, "whole.csv")).x)
    # cut so early that the row has fewer cells: dropped too, not an error
    with pytest.warns(LogWarning, match="line 7"):
        assert len(read_log(write(tmp_path, whole + "0.05,0.1", "short.csv"))) == 5
    # a file the fast parser cannot read (quoted cells) takes the careful reader: same rule
    quoted = whole.replace("0.1,", '"0.1",') + '0.05,"0.1",0.2'
    with pytest.warns(LogWarning, match="line 7"):
        assert np.array_equal(read_log(write(tmp_path, quoted, "quoted.csv")).x, log.x)


def test_the_fast_reader_and_the_cell_by_cell_reader_read_the_same_numbers(tmp_path):
    from adaptkin.io.csv_table import read_numeric_table

    rng = np.random.default_rng(3)
    K = 2000
    t = np.cumsum(rng.uniform(1e-4, 2e-3, K))
    x = rng.normal(size=(K, 3)) * 10.0 ** rng.integers(-9, 3, size=(K, 3))
    x[rng.uniform(size=K) < 0.1] = np.nan
    x[rng.uniform(size=(K, 3)) < 0.02] = np.nan  # single empty cells, also the last column
    log = MeasurementLog(t, ("a", "b"), rng.normal(size=(K, 2)), ("x", "y", "z"), x)
    path = log.write(tmp_path / "l.csv")
    table = read_numeric_table(path)
    assert table is not None and table.unterminated is None  # the fast path takes it
    fast = read_log(path)
    spaced = path.read_text().replace(",", " ,")  # the fast parser refuses: cell by cell
    assert read_numeric_table(write(tmp_path, spaced, "spaced.csv")) is None
    careful = read_log(tmp_path / "spaced.csv")
    for a, b in ((fast.t, careful.t), (fast.q, careful.q), (fast.x, careful.x), (fast.x, x)):
        assert np.array_equal(a, b, equal_nan=True)
