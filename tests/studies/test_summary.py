"""The summary of a study's rows: groups per varied factor, bins, success, worst runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from adaptkin.studies.run_one import empty_row
from adaptkin.studies.run_spec import RunSpec
from adaptkin.studies.summary import BINS, plot_summary, summarise, varied_factors


def rows() -> list[dict[str, object]]:
    """40 rows: two estimators, 20 drawn noise levels; held-out RMS = 1 + 10 * noise [mm] for
    ``sum``, twice that for ``stack``; every fourth ``stack`` run failed."""
    rng = np.random.default_rng(0)
    out = []
    for estimator in ("sum", "stack"):
        for k, noise in enumerate(rng.uniform(0, 1e-4, 20)):
            run = RunSpec(robot="ur5", estimator=estimator, noise_std=float(noise), seed=k)
            failed = estimator == "stack" and k % 4 == 0
            row = empty_row(run, "RunTimeout: too slow" if failed else "")
            if not failed:
                scale = 1.0 if estimator == "sum" else 2.0
                row.update(
                    heldout_rms_mm=scale * (1 + 1e4 * noise),
                    time_to_1mm_s=math.nan if scale > 1 else 0.5,
                    time_to_100um_s=math.nan,
                    duration=5.0,
                )
            out.append(row)
    return out


def test_groups_per_factor_with_numeric_draws_in_quantile_bins() -> None:
    data = rows()
    assert varied_factors(data) == ["noise_std", "estimator", "seed"]
    summary = summarise(data, "spec.toml", worst=3)
    assert (summary.runs, summary.failed) == (40, 5)
    by_estimator = {g.level: g for g in summary.groups["estimator"]}
    assert by_estimator["sum"].success == 1.0 and by_estimator["stack"].success == 0.75
    assert by_estimator["sum"].reached_1mm == 20 and by_estimator["stack"].reached_1mm == 0
    assert by_estimator["sum"].time_1mm_s == 0.5 and math.isnan(by_estimator["stack"].time_1mm_s)
    ok_sum = sorted(r["heldout_rms_mm"] for r in data if r["estimator"] == "sum")
    assert by_estimator["sum"].heldout_median_mm == np.median(ok_sum)
    bins = summary.groups["noise_std"]
    assert len(bins) == BINS and sum(g.runs for g in bins) == 40
    assert [g.runs for g in bins] == [10, 10, 10, 10]  # quantile bins of 40 distinct values
    noise = sorted(float(r["noise_std"]) for r in data)
    assert bins[0].level == f"[{noise[0]:.3g}, {np.quantile(noise, 0.25):.3g}]"
    assert bins[-1].level.endswith(f", {noise[-1]:.3g}]")


def test_the_worst_runs_are_the_failed_ones_then_the_largest_error() -> None:
    data = rows()
    worst = summarise(data, "s.toml", worst=7).worst
    assert [bool(r["error"]) for r in worst] == [True] * 5 + [False] * 2
    largest = sorted((r["heldout_rms_mm"] for r in data if not r["error"]), reverse=True)[:2]
    assert [r["heldout_rms_mm"] for r in worst[5:]] == largest
    assert worst[0]["command"] == f"adaptkin study s.toml --only {worst[0]['run_id']}"
    text = summarise(data, "s.toml").text()
    assert "40 runs, 5 failed (success rate 87.5%)" in text and "by noise_std:" in text


def test_the_plot_is_written(tmp_path: Path) -> None:
    path = plot_summary(rows(), tmp_path / "summary.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
