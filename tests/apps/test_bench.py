"""The benchmark command runs and writes well-formed JSON (timings are printed, never asserted)."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.arms.cases import CASES, GEOMETRIC_CASES

REQUIRED = ("case", "step_us_median", "step_us_p99", "floor_us", "sim_20s_wall_s")
PARTS = ("pinocchio_us", "regressor_us", "solve_us", "update_us", "stack_us", "other_us")


def test_bench_quick_writes_every_case_with_the_required_keys(tmp_path):
    out, table = tmp_path / "bench.json", tmp_path / "bench.md"
    result = CliRunner().invoke(
        main, ["bench", "--quick", "--json", str(out), "--markdown", str(table)]
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(out.read_text())
    markdown = table.read_text().splitlines()
    assert markdown[0].count("|") == len(CASES) + 2  # a column per case
    median_row = next(line for line in markdown if line.startswith("| step median |"))
    cells = [float(c) for c in median_row.strip("|").split("|")[1:]]
    assert cells == [round(row["step_us_median"], 1) for row in rows]
    assert isinstance(rows, list)
    assert [row["case"] for row in rows] == list(CASES)
    for row in rows:
        # the full-model cases time the step and the run only (no Pinocchio floor, no parts)
        full = row["case"] in GEOMETRIC_CASES
        required = tuple(k for k in REQUIRED if not (full and k == "floor_us"))
        for key in required + (() if full else PARTS) + ("peak_rss_mb", "run_rss_mb"):
            assert key in row, (row["case"], key)
        for key in required[1:] + ("peak_rss_mb",):
            assert isinstance(row[key], float) and math.isfinite(row[key]) and row[key] > 0
        assert row["step_us_p99"] >= row["step_us_median"]
        assert row["quick"] is True and row["steps_timed"] > 0
        assert row["machine"]["nproc"] >= 1


def test_bench_rejects_an_unknown_case():
    result = CliRunner().invoke(main, ["bench", "--quick", "--cases", "nope", "--no-memory"])
    assert result.exit_code != 0
    assert "paper_2link" in result.output


def test_accuracy_quick_writes_runs_and_summary(tmp_path):
    out, table = tmp_path / "accuracy.json", tmp_path / "accuracy.md"
    result = CliRunner().invoke(
        main, ["accuracy", "--quick", "--json", str(out), "--markdown", str(table)]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    rows = table.read_text().splitlines()
    assert len(rows) == 2 + len(data["summary"])  # header, rule, one row per summary entry
    assert all(r.startswith("| `") and r.count("|") == 12 for r in rows[2:])  # + excitation
    assert {(r["case"], r["estimator"], r["noise_mm"]) for r in data["summary"]} == {
        (case, estimator, noise)
        for case in ("ur5_pose6", "panda_pos3")
        for estimator in ("stack", "sum")
        for noise in (0.0, 0.1)
    }
    for run in data["runs"]:
        # the batch fit of noise-free data is exact, and the truth scores zero held-out error
        assert run["heldout_rms_truth_mm"] < 1e-9
        if run["noise_mm"] == 0.0:
            assert run["param_error_batch_m"] < 1e-9
            assert run["heldout_rms_batch_mm"] < 1e-6 < run["heldout_rms_nominal_mm"]


def test_figaroh_and_adaptkin_batch_are_exact_on_noise_free_postures():
    pytest.importorskip("figaroh")
    from adaptkin.apps.peer import peer_run

    row = peer_run(0.0, seed=0, postures=30)
    assert row["heldout_rms_nominal_mm"] > 1.0  # the perturbation is visible
    assert row["heldout_rms_figaroh_mm"] < 1e-6
    assert row["heldout_rms_adaptkin_batch_mm"] < 1e-6
