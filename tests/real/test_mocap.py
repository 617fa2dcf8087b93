"""Static-posture sessions (FIGAROH's CSV layout) read as adaptkin logs, on tiny synthetic files."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.exceptions import InvalidArgument, LogFormatError
from adaptkin.io.logs import read_log
from adaptkin.io.mocap import convert_static_postures, read_static_postures
from adaptkin.model.robot import Robot
from adaptkin.sim.presets import robot_path

# two points, the planar arm's joints, then figaroh-examples' bookkeeping columns
HEADER = "x1,y1,z1,x2,y2,z2,joint1,joint2,t_start_robot,t_end_robot,marker_std_mm"
ROWS = [
    "0.5,0.25,0.125,0.51,0.26,0.13,0.1,-0.2,1638287278.5,1638287285.2,0.28",
    "0.4,-0.1,0.3,0.41,-0.09,0.31,0.3,0.4,1638287295.4,1638287302.0,0.15",
    "0.7,0.0,-0.05,0.71,0.01,-0.04,-1.5,2.0,1638287312.4,1638287318.8,0.18",
]


def session(tmp_path, rows=ROWS, header=HEADER, name="session.csv"):
    path = tmp_path / name
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def problems(path, **kwargs):
    with pytest.raises(LogFormatError) as info:
        read_static_postures(path, **kwargs)
    assert info.value.path == str(path)
    return info.value.problems


@pytest.fixture(scope="module")
def planar():
    return Robot.from_urdf(robot_path("planar_2link"))


def test_one_row_per_posture_indexed_from_zero(tmp_path, planar):
    log = read_static_postures(session(tmp_path), robot=planar)
    assert log.joints == ("joint1", "joint2") and log.axes == ("x", "y", "z")
    assert np.array_equal(log.t, [0.0, 1.0, 2.0])
    assert np.array_equal(log.q, [[0.1, -0.2], [0.3, 0.4], [-1.5, 2.0]])
    assert np.array_equal(log.x, [[0.5, 0.25, 0.125], [0.4, -0.1, 0.3], [0.7, 0.0, -0.05]])
    assert log.measured.all()


def test_a_recording_time_column_is_bookkeeping_not_a_joint(tmp_path, planar):
    # figaroh-examples' TALOS contact session starts with ``t``, its recording time [s]
    rows = [f"{42.4 + 15 * i},{r}" for i, r in enumerate(ROWS)]
    log = read_static_postures(session(tmp_path, rows, "t," + HEADER), robot=planar)
    assert log.joints == ("joint1", "joint2")
    assert np.array_equal(log.t, [0.0, 1.0, 2.0])  # still the posture index
    assert np.array_equal(log.q[2], [-1.5, 2.0])


def test_other_point_and_joint_order(tmp_path):
    log = read_static_postures(session(tmp_path), point=2, joints=("joint2", "joint1"))
    assert log.joints == ("joint2", "joint1")
    assert np.array_equal(log.q[0], [-0.2, 0.1])
    assert np.array_equal(log.x[1], [0.41, -0.09, 0.31])


def test_written_log_has_adaptkin_header_and_reads_back_exactly(tmp_path, planar):
    target = tmp_path / "out" / "log.csv"
    log = convert_static_postures(session(tmp_path), target, robot=planar)
    assert target.read_text().splitlines()[0] == "t,joint1,joint2,x,y,z"
    back = read_log(target, robot=planar)
    assert back.joints == log.joints and back.axes == log.axes
    assert np.array_equal(back.t, log.t) and np.array_equal(back.q, log.q)
    assert np.array_equal(back.x, log.x)


def test_lost_point_is_a_missing_measurement_not_an_error(tmp_path, planar):
    rows = [ROWS[0], ",,,0.41,-0.09,0.31,0.3,0.4,0,0,0", "0.7,nan,-0.05,0,0,0,-1.5,2.0,0,0,0"]
    target = tmp_path / "log.csv"
    log = convert_static_postures(session(tmp_path, rows), target, robot=planar)
    assert list(log.measured) == [True, False, False]
    assert np.isnan(log.x[2]).all()  # a point seen on some axes only is not a measurement
    assert list(read_log(target).measured) == [True, False, False]


def test_unknown_column_is_named_with_the_robot_joints(tmp_path, planar):
    path = session(tmp_path, header=HEADER.replace("joint2", "elbow"))
    found = problems(path, robot=planar)
    assert any("['elbow']" in p and "joint2" in p for p in found)


def test_missing_columns_are_named(tmp_path):
    path = session(tmp_path)
    assert any(
        "missing point columns ['x3', 'y3', 'z3']" in p and "[1, 2]" in p
        for p in problems(path, point=3)
    )
    assert any(
        "missing joint columns ['joint3']" in p for p in problems(path, joints=("joint1", "joint3"))
    )


def test_bad_cells_are_reported_with_line_numbers(tmp_path):
    rows = [
        ROWS[0],
        ROWS[1].replace("0.3,0.4,", "0.3,abc,"),
        ROWS[2].replace("-1.5", "inf"),
        "0.1,0.2",
    ]
    found = problems(session(tmp_path, rows))
    assert any(p.startswith("line 3: joint 'joint2' is not a number") for p in found)
    assert any(p.startswith("line 4: joint 'joint1' is not finite") for p in found)
    assert any(p.startswith("line 5: 2 cells") for p in found)


def test_too_few_postures_and_bad_point_number(tmp_path):
    assert any("1 postures" in p for p in problems(session(tmp_path, ROWS[:1])))
    with pytest.raises(InvalidArgument):
        read_static_postures(session(tmp_path), point=0)
    assert problems(tmp_path / "absent.csv") == ["file not found"]


def test_a_base_body_pose_puts_the_point_in_its_frame_posture_by_posture(tmp_path, planar):
    import pinocchio as pin

    rng = np.random.default_rng(4)
    in_base = rng.uniform(-1, 1, (4, 3))  # the point in the base body's frame
    poses = np.hstack([rng.uniform(-2, 2, (4, 3)), rng.uniform(-0.5, 0.5, (4, 3))])
    header = HEADER + ",xb,yb,zb,phixb,phiyb,phizb,n_window,pose_std_deg"
    rows = []
    for k in range(4):  # the world-frame point the tracker reports, then the body's pose
        p = pin.rpy.rpyToMatrix(*poses[k, 3:]) @ in_base[k] + poses[k, :3]
        cells = [*p, *p, 0.1 * k, -0.1 * k, 1.0, 2.0, 0.3, *poses[k], 500, 0.1]
        rows.append(",".join(repr(float(c)) for c in cells))
    rows[3] = rows[3].replace(repr(float(poses[3, 5])), "nan")  # the body lost: not measured
    path = session(tmp_path, rows=rows, header=header)
    log = read_static_postures(path, robot=planar, base_body="b")
    np.testing.assert_allclose(log.x[:3], in_base[:3], atol=1e-12)
    assert log.measured.tolist() == [True, True, True, False]
    assert log.joints == ("joint1", "joint2")  # the pose and bookkeeping columns are not joints
    world = read_static_postures(path, joints=("joint1", "joint2"))
    assert not np.allclose(world.x[:3], in_base[:3])
    assert any("missing base-body columns ['xc'" in p for p in problems(path, base_body="c"))


def test_convert_postures_writes_the_log_and_says_how_to_read_a_base_body(tmp_path):
    from click.testing import CliRunner

    from adaptkin.apps.cli import main

    urdf = str(robot_path("planar_2link"))
    out = tmp_path / "log.csv"
    result = CliRunner().invoke(main, ["convert", "--urdf", urdf, "--postures",
                                       str(session(tmp_path)), "--point", "2",
                                       "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "3 postures, 3 measured" in result.output
    log = read_log(out)
    assert np.array_equal(log.x[1], [0.41, -0.09, 0.31]) and log.joints == ("joint1", "joint2")
    with_body = session(tmp_path, rows=[r + ",0,0,0,0,0,0" for r in ROWS],
                        header=HEADER + ",xb,yb,zb,phixb,phiyb,phizb", name="body.csv")  # fmt: skip
    refused = CliRunner().invoke(main, ["convert", "--urdf", urdf, "--postures", str(with_body),
                                        "--out", str(out)])  # fmt: skip
    assert refused.exit_code == 2 and "--base-body b" in refused.output
    read = CliRunner().invoke(main, ["convert", "--urdf", urdf, "--postures", str(with_body),
                                     "--base-body", "b", "--out", str(out)])  # fmt: skip
    assert read.exit_code == 0, read.output  # the identity pose: the same points
    assert np.array_equal(read_log(out).x[0], [0.5, 0.25, 0.125])
    both = CliRunner().invoke(main, ["convert", "--urdf", urdf, "--postures", str(with_body),
                                     "--joint-log", str(out), "--out", str(out)])  # fmt: skip
    assert both.exit_code == 2 and "--postures" in both.output


def test_a_6d_session_reads_the_orientation_as_a_rotation_vector(tmp_path, planar):
    """``phix1..phiz1`` (roll-pitch-yaw, R = Rz Ry Rx) become ``rx, ry, rz`` with exp3(r) = R,
    in the tracker frame, and with a base body in that body's frame (R_b^T R)."""
    import pinocchio as pin

    rng = np.random.default_rng(5)
    rpy = rng.uniform(-1.2, 1.2, (4, 3))
    body = np.hstack([rng.uniform(-2, 2, (4, 3)), rng.uniform(-0.5, 0.5, (4, 3))])
    header = "x1,y1,z1,phix1,phiy1,phiz1,joint1,joint2,xb,yb,zb,phixb,phiyb,phizb"
    rows = [",".join(repr(float(c)) for c in [0.1 * k, 0.2, 0.3, *rpy[k], 0.1, 0.2, *body[k]])
            for k in range(4)]  # fmt: skip
    rows[2] = rows[2].replace(repr(float(rpy[2, 1])), "", 1)  # an angle lost: not measured
    path = session(tmp_path, rows=rows, header=header)
    log = read_static_postures(path, joints=("joint1", "joint2"), orientation=True)
    assert log.axes == ("x", "y", "z", "rx", "ry", "rz")
    assert log.measured.tolist() == [True, True, False, True]
    for k in (0, 1, 3):
        R = pin.rpy.rpyToMatrix(*rpy[k])
        np.testing.assert_allclose(pin.exp3(log.x[k, 3:]), R, atol=1e-12)
        np.testing.assert_allclose(log.x[k, :3], [0.1 * k, 0.2, 0.3], atol=0)
        in_body = read_static_postures(path, robot=planar, orientation=True, base_body="b")
        Rb = pin.rpy.rpyToMatrix(*body[k, 3:])
        np.testing.assert_allclose(pin.exp3(in_body.x[k, 3:]), Rb.T @ R, atol=1e-12)
        np.testing.assert_allclose(in_body.x[k, :3], Rb.T @ (log.x[k, :3] - body[k, :3]),
                                   atol=1e-12)  # fmt: skip
    assert read_static_postures(path, robot=planar, base_body="b").axes == ("x", "y", "z")
    assert read_static_postures(path, robot=planar, base_body="b").measured.all()
    missing = problems(session(tmp_path, name="points.csv"), orientation=True)
    assert any("orientation asked, missing columns ['phix1', 'phiy1', 'phiz1']" in p
               and "bodies with 'phix<k>' in this file: none" in p for p in missing)  # fmt: skip


def test_convert_postures_with_orientation_writes_a_pose_log(tmp_path):
    from click.testing import CliRunner

    from adaptkin.apps.cli import main

    urdf = str(robot_path("planar_2link"))
    header = "x1,y1,z1,phix1,phiy1,phiz1,joint1,joint2"
    path = session(tmp_path, rows=["0.5,0.2,0.1,0.3,-0.2,0.1,0.1,-0.2", "0.4,0,0,0,0,0,0.3,0.4"],
                   header=header)  # fmt: skip
    out = tmp_path / "pose.csv"
    result = CliRunner().invoke(main, ["convert", "--urdf", urdf, "--postures", str(path),
                                       "--orientation", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "x, y, z, rx, ry, rz" in result.output
    assert out.read_text().splitlines()[0] == "t,joint1,joint2,x,y,z,rx,ry,rz"
    np.testing.assert_allclose(read_log(out).x[1], [0.4, 0, 0, 0, 0, 0], atol=1e-15)
    refused = CliRunner().invoke(main, ["convert", "--urdf", urdf, "--joint-log", str(out),
                                        "--tracker-log", str(out), "--orientation",
                                        "--out", str(out)])  # fmt: skip
    assert refused.exit_code == 2 and "--orientation" in refused.output
