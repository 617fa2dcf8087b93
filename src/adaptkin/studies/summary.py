r"""What a study's table says: success rate, held-out error and convergence time per factor.

:func:`summarise` groups the rows (:func:`adaptkin.studies.table.read_rows`) by each factor the
study varied (a column of :data:`~adaptkin.studies.run_spec.FACTORS`, or ``arm``, with more than
one value; a numeric factor with more than :data:`MAX_LEVELS` values, as random draws give, is cut
into :data:`BINS` quantile bins) and gives per group: runs, the fraction without error, the median
and 90th percentile of the held-out position RMS ``heldout_rms_mm`` [mm] of the finished runs, and
the median time to 1 mm and 0.1 mm held-out RMS [s] of the runs that got there (with how many
did). It lists the worst runs (failed ones first, then the largest held-out RMS) with the command
that runs one alone. :func:`plot_summary` draws the held-out RMS and the time to 0.1 mm against
each factor; :func:`study_summary` does both for a study folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.studies.run_spec import FACTORS
from adaptkin.studies.table import read_rows

__all__ = [
    "BINS",
    "MAX_LEVELS",
    "FactorGroup",
    "StudySummary",
    "plot_summary",
    "study_summary",
    "summarise",
    "varied_factors",
]

#: A numeric factor with more distinct values than this is binned.
MAX_LEVELS = 8
#: Quantile bins of a binned factor.
BINS = 4


@dataclass(frozen=True)
class FactorGroup:
    """The runs of one value (or bin) of a factor.

    Attributes:
        factor: The factor's column.
        level: Its value, or ``"[lo, hi]"`` for a bin.
        runs: Runs in the group.
        success: Fraction finished without error.
        heldout_median_mm, heldout_p90_mm: Held-out RMS of the finished runs [mm].
        time_1mm_s, time_100um_s: Median time to 1 mm and 0.1 mm of the runs that got there [s].
        reached_1mm, reached_100um: How many got there.
    """

    factor: str
    level: str
    runs: int
    success: float
    heldout_median_mm: float
    heldout_p90_mm: float
    time_1mm_s: float
    time_100um_s: float
    reached_1mm: int
    reached_100um: int


@dataclass(frozen=True)
class StudySummary:
    """A study's summary: counts, :class:`FactorGroup` per factor level, the worst runs.

    Attributes:
        runs, failed: Rows in the table; rows with an error.
        groups: Per varied factor, its groups.
        worst: The worst rows (failed first, then by held-out RMS), with ``command``.
    """

    runs: int
    failed: int
    groups: dict[str, list[FactorGroup]]
    worst: list[dict[str, Any]]

    @property
    def success_rate(self) -> float:
        return 1.0 - self.failed / self.runs if self.runs else float("nan")

    def text(self) -> str:
        """The summary as plain-text tables."""
        lines = [
            f"{self.runs} runs, {self.failed} failed (success rate {self.success_rate:.1%})",
            "",
        ]
        header = (
            f"{'level':>22} {'runs':>6} {'ok':>6} {'held-out med [mm]':>18} {'p90 [mm]':>10} "
            f"{'t 1mm [s]':>10} {'reached':>8} {'t 0.1mm [s]':>12} {'reached':>8}"
        )
        for factor, groups in self.groups.items():
            lines += [f"by {factor}:", header]
            for g in groups:
                lines.append(
                    f"{g.level:>22} {g.runs:>6} {g.success:>6.0%} {g.heldout_median_mm:>18.4g} "
                    f"{g.heldout_p90_mm:>10.4g} {g.time_1mm_s:>10.3g} {g.reached_1mm:>8} "
                    f"{g.time_100um_s:>12.3g} {g.reached_100um:>8}"
                )
            lines.append("")
        if self.worst:
            lines.append("worst runs:")
            for row in self.worst:
                what = row["error"] or f"held-out RMS {row['heldout_rms_mm']:.4g} mm"
                lines.append(f"  {row['run_id']} ({row['arm']}, seed {row['seed']}): {what}")
                lines.append(f"    {row['command']}")
        return "\n".join(lines)


def varied_factors(rows: list[dict[str, Any]]) -> list[str]:
    """The factors (``arm`` and :data:`FACTORS`) with more than one value in ``rows``."""
    return [k for k in ("arm", *FACTORS) if len({r[k] for r in rows}) > 1]


def _levels(rows: list[dict[str, Any]], factor: str) -> list[tuple[str, list[dict[str, Any]]]]:
    values = sorted({r[factor] for r in rows})
    numeric = all(isinstance(v, (int, float)) for v in values)
    if not numeric or len(values) <= MAX_LEVELS:
        return [
            (f"{v:.4g}" if numeric else str(v), [r for r in rows if r[factor] == v]) for v in values
        ]
    x = np.array([r[factor] for r in rows], dtype=float)
    edges = np.quantile(x, np.linspace(0, 1, BINS + 1))
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BINS - 1)
    return [
        (
            f"[{edges[b]:.3g}, {edges[b + 1]:.3g}]",
            [r for r, i in zip(rows, index, strict=True) if i == b],
        )
        for b in range(BINS)
        if (index == b).any()
    ]


def _group(factor: str, level: str, rows: list[dict[str, Any]]) -> FactorGroup:
    ok = [r for r in rows if not r["error"]]
    heldout = np.array([r["heldout_rms_mm"] for r in ok], dtype=float)
    t1 = np.array([r["time_to_1mm_s"] for r in ok], dtype=float)
    t01 = np.array([r["time_to_100um_s"] for r in ok], dtype=float)

    def median(values: np.ndarray) -> float:
        values = values[np.isfinite(values)]
        return float(np.median(values)) if values.size else float("nan")

    return FactorGroup(
        factor,
        level,
        len(rows),
        len(ok) / len(rows),
        median(heldout),
        float(np.percentile(heldout, 90)) if heldout.size else float("nan"),
        median(t1),
        median(t01),
        int(np.isfinite(t1).sum()),
        int(np.isfinite(t01).sum()),
    )


def summarise(
    rows: list[dict[str, Any]], spec_path: str | Path = "SPEC", worst: int = 5
) -> StudySummary:
    """Summarise a study's rows (see the module docstring).

    Args:
        rows: The table's rows.
        spec_path: The spec named in the reproducing commands.
        worst: How many worst runs to list.
    """
    groups = {
        factor: [_group(factor, level, group) for level, group in _levels(rows, factor)]
        for factor in varied_factors(rows)
    }

    def badness(row: dict[str, Any]) -> tuple[int, float]:
        value = row["heldout_rms_mm"]
        return (1 if row["error"] else 0, value if value == value else np.inf)

    ranked = sorted(rows, key=badness, reverse=True)[:worst]
    listed = [
        {**row, "command": f"adaptkin study {spec_path} --only {row['run_id']}"} for row in ranked
    ]
    failed = sum(1 for r in rows if r["error"])
    return StudySummary(len(rows), failed, groups, listed)


def plot_summary(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Held-out RMS [mm] and time to 0.1 mm [s] against each varied factor, one column per
    factor, written to ``path`` (PNG). Runs that never reach 0.1 mm are drawn at the top, as
    crosses; failed runs are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = varied_factors(rows) or ["seed"]
    ok = [r for r in rows if not r["error"]]
    fig, axes = plt.subplots(2, len(factors), figsize=(3.2 * len(factors), 5.6), squeeze=False)
    for column, factor in enumerate(factors):
        values = [r[factor] for r in ok]
        numeric = all(isinstance(v, (int, float)) for v in values)
        if numeric:
            x = np.array(values, dtype=float)
        else:
            names = sorted(set(values))
            x = np.array([names.index(v) for v in values], dtype=float)
        heldout = np.array([r["heldout_rms_mm"] for r in ok], dtype=float)
        time_to = np.array([r["time_to_100um_s"] for r in ok], dtype=float)
        top, bottom = axes[0][column], axes[1][column]
        top.scatter(x, heldout, s=8)
        top.set_yscale("log")
        reached = np.isfinite(time_to)
        bottom.scatter(x[reached], time_to[reached], s=8)
        duration = max((r["duration"] for r in ok), default=1.0)
        bottom.scatter(x[~reached], np.full((~reached).sum(), duration), marker="x", s=12)
        for ax in (top, bottom):
            ax.set_xlabel(factor)
            if not numeric:
                ax.set_xticks(range(len(names)), names)
            elif np.nanmax(np.abs(x), initial=0.0) < 1e-2:
                ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        top.set_ylabel("held-out RMS [mm]" if column == 0 else "")
        bottom.set_ylabel("time to 0.1 mm [s] (x: never)" if column == 0 else "")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def study_summary(out: str | Path, plot: bool = True, worst: int = 5) -> StudySummary:
    """Summarise the study in folder ``out``; with ``plot``, also ``out/summary.png``.

    ``out/summary.txt`` gets :meth:`StudySummary.text`.

    Raises:
        InvalidArgument: ``out`` holds no table.
        MissingExtra: pyarrow is not installed.
    """
    out = Path(out)
    rows = read_rows(out)
    if not rows:
        raise InvalidArgument("out", f"{out} holds no study table (no {out}/table/part-*.parquet)")
    summary = summarise(rows, out / "spec.toml", worst)
    (out / "summary.txt").write_text(summary.text() + "\n")
    if plot:
        plot_summary(rows, out / "summary.png")
    return summary
