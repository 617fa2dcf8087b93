"""``adaptkin identify --bag`` and ``adaptkin convert`` on the simulated bags."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.catalogue import get_robot
from adaptkin.io.logs import read_log
from adaptkin.model.robot import Robot
from bags.bag_cases import JOINTS, LATENCY

UR5 = str(get_robot("ur5").urdf_path)


def run(args: list[str], status: int = 0) -> str:
    result = CliRunner().invoke(main, args)
    assert result.exit_code == status, result.output + repr(result.exception)
    return result.output


def test_identify_from_a_bag_writes_what_identify_from_its_csv_writes(
    tmp_path: Path, bags: dict
) -> None:
    common = ["--urdf", UR5, "--frame", "tool0"]
    output = run(["identify", *common, "--bag", str(bags["ros1"]), "--measurement",
                  "/tracker/pose:position", "--out", str(tmp_path / "bag")])  # fmt: skip
    assert "latency 37.0" in output and "dropped in joint-state gaps" in output
    alignment = json.loads((tmp_path / "bag" / "alignment.json").read_text())
    assert abs(alignment["latency_s"] - LATENCY) < 1e-3
    assert alignment["latency_source"] == "estimated" and alignment["dropped_in_joint_gaps"] > 0
    for name in ("calibrated.urdf", "calibrated_streaming.urdf", "results.json", "report.md"):
        assert (tmp_path / "bag" / name).is_file()
    # the same as identify on the aligned CSV log it wrote
    csv = tmp_path / "bag" / "aligned_log.csv"
    run(["identify", *common, "--log", str(csv), "--joints", ",".join(JOINTS),
         "--out", str(tmp_path / "csv")])  # fmt: skip
    for name in ("calibrated.urdf", "results.json"):
        assert (tmp_path / "bag" / name).read_bytes() == (tmp_path / "csv" / name).read_bytes()


def test_convert_writes_the_documented_csv_log(tmp_path: Path, bags: dict, ur5: Robot) -> None:
    out = tmp_path / "log.csv"
    output = run(["convert", "--urdf", UR5, "--bag", str(bags["sqlite3"]), "--measurement",
                  "/tracker/pose", "--child-frame", "marker", "--latency", "0.037", "--joints",
                  ",".join(JOINTS), "--out", str(out)])  # fmt: skip
    assert "latency 37.000 ms (fixed)" in output
    log = read_log(out, robot=ur5)
    assert log.joints == tuple(JOINTS) and log.axes == ("x", "y", "z")
    assert out.read_text().splitlines()[0] == "t," + ",".join(JOINTS) + ",x,y,z"
    report = json.loads(out.with_suffix(".alignment.json").read_text())
    assert report["used"] == len(log) and report["latency_s"] == 0.037
    assert np.all(np.diff(log.t) > 0)


def test_bag_options_errors_are_one_line(tmp_path: Path, bags: dict) -> None:
    out = str(tmp_path / "o")
    common = ["identify", "--urdf", UR5, "--frame", "tool0", "--out", out]
    cases = [
        (["--bag", str(bags["mcap"]), "--measurement", "/mocap"], "no topic '/mocap'"),
        (["--bag", str(bags["mcap"])], "--measurement"),
        ([], "exactly one of --log CSV and --bag PATH"),
        (["--bag", str(bags["mcap"]), "--measurement", "/tracker/pose:twist"], "FIELD one of"),
    ]
    for extra, text in cases:
        lines = [x for x in run([*common, *extra], status=2).splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith("Error: ") and text in lines[0], lines
    lines = run(["convert", "--urdf", UR5, "--bag", str(bags["mcap"]), "--measurement",
                 "/tracker/pose", "--out", out], status=2)  # fmt: skip
    assert "--frame" in lines and "--latency" in lines
