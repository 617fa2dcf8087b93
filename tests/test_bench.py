"""The benchmark command runs and writes well-formed JSON (timings are printed, never asserted)."""

from __future__ import annotations

import json
import math

from click.testing import CliRunner

from adaptkin.bench import CASES
from adaptkin.cli import main

REQUIRED = ("case", "step_us_median", "step_us_p99", "floor_us", "sim_20s_wall_s")
PARTS = ("pinocchio_us", "regressor_us", "solve_us", "update_us", "stack_us", "other_us")


def test_bench_quick_writes_every_case_with_the_required_keys(tmp_path):
    out = tmp_path / "bench.json"
    result = CliRunner().invoke(main, ["bench", "--quick", "--json", str(out)])
    assert result.exit_code == 0, result.output
    rows = json.loads(out.read_text())
    assert isinstance(rows, list)
    assert [row["case"] for row in rows] == list(CASES)
    for row in rows:
        for key in REQUIRED + PARTS + ("peak_rss_mb", "run_rss_mb"):
            assert key in row, (row["case"], key)
        for key in REQUIRED[1:] + ("peak_rss_mb",):
            assert isinstance(row[key], float) and math.isfinite(row[key]) and row[key] > 0
        assert row["step_us_p99"] >= row["step_us_median"]
        assert row["quick"] is True and row["steps_timed"] > 0
        assert row["machine"]["nproc"] >= 1


def test_bench_rejects_an_unknown_case():
    result = CliRunner().invoke(main, ["bench", "--quick", "--cases", "nope", "--no-memory"])
    assert result.exit_code != 0
    assert "paper_2link" in result.output
