"""Studies on Dask: a worker killed mid-study, resuming, failed runs as rows, the command."""

from __future__ import annotations

import math
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.sim.presets import robot_path
from adaptkin.studies.run_one import RESULT_COLUMNS, run_one
from adaptkin.studies.run_spec import RunSpec
from adaptkin.studies.runner import StudyProgress, connect, run_study
from adaptkin.studies.spec import StudySpec, load_spec
from adaptkin.studies.summary import study_summary
from adaptkin.studies.table import read_rows, table_dir


def small_study(seeds: int = 4) -> StudySpec:
    """UR5 (6-D task) and the paper's arm, short runs at 250 Hz, and one arm that cannot run."""
    return StudySpec.from_dict(
        {
            "study": {"name": "test", "timeout": 120.0},
            "defaults": {"duration": 0.5, "rate": 250.0, "noise_std": 1e-4},
            "arms": [
                {"name": "ur5", "robot": "ur5", "axes": "x,y,z,rx,ry,rz"},
                {
                    "name": "paper",
                    "urdf": str(robot_path("planar_2link")),
                    "frame": "ee_link",
                    "axes": "x,y",
                    "params": "joint2.x,ee_joint.x",
                },
                {"name": "broken", "robot": "ur5", "axes": "x,y,z", "joints": "no_such_joint"},
            ],
            "grid": {"seed": list(range(seeds))},
            "random": {"glitch_rate": {"uniform": [0.0, 0.02]}},
        }
    )


def same(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Columns (but wall time) where two rows differ; NaN equals NaN."""
    return [
        key
        for key in a
        if key != "wall_s"
        and a[key] != b[key]
        and not (isinstance(a[key], float) and math.isnan(a[key]) and math.isnan(b[key]))
    ]


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    client, local = connect(workers=2)
    yield client
    client.close()
    local.close()


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    out = tmp_path_factory.mktemp("serial")
    outcome = run_study(small_study(), out, serial=True)
    assert outcome.done == outcome.total == 12
    return {row["run_id"]: row for row in read_rows(out)}


def test_workers_run_one_thread_for_numba_and_blas(cluster: Any) -> None:
    assert sorted(cluster.nthreads().values()) == [1, 1]
    values = cluster.run(
        lambda: [
            os.environ.get(k)
            for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        ]
    )
    assert all(v == ["1", "1", "1"] for v in values.values())


def test_a_worker_killed_mid_study_leaves_the_table_complete_and_equal_to_a_serial_run(
    cluster: Any, serial_rows: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    killed: list[int] = []

    def kill_one(state: StudyProgress) -> None:
        if killed or state.done < 2:
            return
        processing = cluster.processing()
        busy = [address for address, keys in processing.items() if keys]
        assert busy, "no worker had a run in flight"
        pid = cluster.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    outcome = run_study(small_study(), tmp_path, client=cluster, progress=kill_one)
    assert killed, "the study ended before a worker could be killed"
    assert outcome.done == outcome.total == 12
    rows = {row["run_id"]: row for row in read_rows(tmp_path)}
    assert rows.keys() == serial_rows.keys()
    for run_id, row in rows.items():
        assert same(row, serial_rows[run_id]) == [], run_id
    assert sum(1 for r in rows.values() if r["error"]) == 4  # the broken arm's, and only those
    paper = [r for r in rows.values() if r["arm"] == "paper"]
    assert all(r["heldout_rms_mm"] < 0.5 * r["heldout_nominal_mm"] for r in paper)


def test_a_failing_run_is_a_row_with_its_error(serial_rows: dict[str, dict[str, Any]]) -> None:
    broken = [r for r in serial_rows.values() if r["arm"] == "broken"]
    assert len(broken) == 4
    for row in broken:
        assert row["error"].startswith("JointNotFound: ") and "no_such_joint" in row["error"]
        assert math.isnan(row["heldout_rms_mm"]) and row["n_params"] == -1
    timed_out = run_one(RunSpec(robot="ur5", axes="x,y,z,rx,ry,rz", duration=2.0, timeout=0.05))
    assert timed_out["error"].startswith("RunTimeout: ")
    assert set(RESULT_COLUMNS) <= set(timed_out)


def test_a_study_started_again_runs_only_what_is_missing(tmp_path: Path) -> None:
    spec = small_study(seeds=2)
    first = run_study(spec, tmp_path, serial=True)
    assert (first.done, first.skipped) == (6, 0)
    again = run_study(spec, tmp_path, serial=True)
    assert (again.done, again.skipped) == (0, 6)
    retried = run_study(spec, tmp_path, serial=True, retry_failed=True)
    assert (retried.done, retried.skipped) == (2, 4)  # the broken arm's two runs
    assert len(read_rows(tmp_path)) == 6
    larger = small_study(seeds=3)
    with pytest.raises(Exception, match="holds another study"):
        run_study(larger, tmp_path, serial=True)


def test_a_lost_part_is_run_again(tmp_path: Path) -> None:
    spec = small_study(seeds=2)
    run_study(spec, tmp_path, serial=True)
    ids = {r["run_id"] for r in read_rows(tmp_path)}
    parts = sorted(table_dir(tmp_path).glob("part-*.parquet"))
    parts[-1].unlink()
    lost = ids - {r["run_id"] for r in read_rows(tmp_path)}
    assert lost
    again = run_study(spec, tmp_path, serial=True)
    assert again.done == len(lost)
    assert {r["run_id"] for r in read_rows(tmp_path)} == ids


def test_the_command_on_a_running_scheduler_then_its_summary(cluster: Any, tmp_path: Path) -> None:
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(small_study(seeds=2).toml_text())
    out = tmp_path / "out"
    runner = CliRunner()
    result = runner.invoke(
        main,
        [
            "study",
            str(spec_path),
            "--out",
            str(out),
            "--scheduler",
            cluster.scheduler_info()["address"],
        ],
    )
    assert result.exit_code == 0, result.output
    assert "runs/s" in result.output and "scheduler overhead" in result.output
    summary = runner.invoke(main, ["study", "--summary", str(out)])
    assert summary.exit_code == 0, summary.output
    assert "6 runs, 2 failed" in summary.output
    assert (out / "summary.png").stat().st_size > 0
    worst = study_summary(out, plot=False).worst[0]
    assert worst["error"]
    assert worst["command"] == f"adaptkin study {out / 'spec.toml'} --only {worst['run_id']}"
    good = next(r for r in read_rows(out) if not r["error"])
    alone = runner.invoke(main, ["study", str(out / "spec.toml"), "--only", good["run_id"]])
    assert alone.exit_code == 0, alone.output
    assert f"heldout_rms_mm = {good['heldout_rms_mm']!r}" in alone.output


def test_a_bad_spec_on_the_command_line_is_one_line_naming_the_key(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[[arms]]\nrobot = "ur5"\n[grid]\nnoise = [0.0]\n')
    result = CliRunner().invoke(main, ["study", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "InvalidArgument: grid.noise: unknown key" in result.output


def test_a_finished_row_reaches_the_disk_without_waiting_for_the_next(tmp_path: Path) -> None:
    import time

    from adaptkin.studies.run_one import empty_row
    from adaptkin.studies.table import TableWriter

    writer = TableWriter(tmp_path, flush_seconds=0.2)
    try:
        writer.add(empty_row(RunSpec(robot="ur5"), "an error"))
        for _ in range(200):  # the background thread writes it; polled for up to 20 s
            if writer.parts:
                break
            time.sleep(0.1)
        assert len(writer.parts) == 1
        assert [r["error"] for r in read_rows(tmp_path)] == ["an error"]
    finally:
        writer.close()
    assert len(writer.parts) == 1  # nothing left to write at close


def test_a_runner_killed_mid_study_resumes_where_its_table_stops(tmp_path: Path) -> None:
    import subprocess
    import sys
    import time

    # 16 UR5 runs of 1 s: the study outlasts the first part, written 0.3 s after the first row
    spec = StudySpec.from_dict(
        {
            "defaults": {"duration": 1.0, "rate": 250.0},
            "arms": [{"name": "ur5", "robot": "ur5", "axes": "x,y,z,rx,ry,rz"}],
            "grid": {"seed": list(range(16))},
        }
    )
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(spec.toml_text())
    out = tmp_path / "out"
    command = [sys.executable, "-m", "adaptkin.apps.cli", "study", str(spec_path), "--out"]
    src = str(Path(__file__).resolve().parents[2] / "src")
    env = {**os.environ, "PYTHONPATH": src}
    arguments = [*command, str(out), "--serial", "--flush-seconds", "0.3"]
    runner = subprocess.Popen(arguments, env=env, stdout=subprocess.DEVNULL)
    try:
        for _ in range(1200):  # until the first part is written (polled for up to 120 s)
            if list(table_dir(out).glob("part-*.parquet")) or runner.poll() is not None:
                break
            time.sleep(0.1)
        assert runner.poll() is None, "the study ended before it could be killed"
        runner.send_signal(signal.SIGKILL)
    finally:
        runner.wait()
    before = {r["run_id"] for r in read_rows(out)}
    assert 0 < len(before) < 16
    outcome = run_study(load_spec(spec_path), out, serial=True)
    assert (outcome.skipped, outcome.done) == (len(before), 16 - len(before))
    rows = read_rows(out)
    assert len(rows) == 16 and {r["run_id"] for r in rows} == {r.run_id for r in spec.runs()}
