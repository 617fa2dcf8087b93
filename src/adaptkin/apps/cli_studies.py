"""``adaptkin bench`` and ``adaptkin accuracy``: the benchmark and the accuracy study.

Figures in docs/performance.md (:mod:`adaptkin.apps.bench`, :mod:`adaptkin.apps.accuracy`,
:mod:`adaptkin.apps.peer`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from adaptkin.apps.cli_common import (
    console,
    given_on_command_line,
    library_errors,
    parse_floats,
    stages,
)
from adaptkin.exceptions import InvalidArgument


def _write_json(path: Path, content: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(content, indent=2))


@click.command()
@click.option("--json", "json_path", type=click.Path(path_type=Path), help="write the figures here")
@click.option("--quick", is_flag=True, help="short runs (seconds, for smoke tests)")
@click.option(
    "--cases",
    help="comma-separated subset of: paper_2link, ur5_pose6, panda_pos3, ur5_pose6_stack, "
    "panda_pos3_stack, ur5_full",
)
@click.option("--no-memory", is_flag=True, help="skip the peak-memory subprocess")
@click.option(
    "--markdown",
    "markdown_path",
    type=click.Path(path_type=Path),
    help="also write the table as Markdown",
)
@library_errors
def bench(
    json_path: Path | None,
    quick: bool,
    cases: str | None,
    no_memory: bool,
    markdown_path: Path | None,
) -> None:
    """Time the control step, its parts and the Pinocchio floor; simulation speed; memory."""
    from adaptkin.apps.bench import bench_markdown, bench_table, run_bench

    names = None if cases is None else [c.strip() for c in cases.split(",") if c.strip()]
    with stages("bench") as stage:
        rows = run_bench(names, quick=quick, memory=not no_memory, progress=stage)
    console.print(bench_table(rows))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(rows, indent=2))
        console.print(f"wrote {json_path}")
    if markdown_path is not None:
        markdown_path.parent.mkdir(parents=True, exist_ok=True)
        markdown_path.write_text(bench_markdown(rows))
        console.print(f"wrote {markdown_path}")


@click.command()
@click.option("--json", "json_path", type=click.Path(path_type=Path), help="write every run here")
@click.option("--quick", is_flag=True, help="one seed, two noise levels, 2 s runs (smoke test)")
@click.option("--seeds", type=int, default=3, show_default=True, help="seeds per noise level")
@click.option("--duration", type=float, default=10.0, show_default=True, help="run length [s]")
@click.option(
    "--estimators",
    default="stack,sum",
    show_default=True,
    help="comma-separated online estimators: stack, stack200, sum",
)
@click.option(
    "--excitations",
    default="default",
    show_default=True,
    help="comma-separated excitations: default, designed, active (docs/method.md)",
)
@click.option(
    "--cases",
    default=None,
    help="comma-separated cases (default ur5_pose6,panda_pos3; also ur5_full, the full model)",
)
@click.option("--noise-levels", default=None, help="comma-separated noise levels [mm]")
@click.option(
    "--online-parameters",
    type=click.Choice(["identifiable", "all"]),
    default="identifiable",
    show_default=True,
    help="full-model cases (ur5_full): what the controller estimates, as simulate's option",
)
@click.option("--peer", is_flag=True, help="also FIGAROH on static UR5 postures (bench extra)")
@click.option(
    "--markdown",
    "markdown_path",
    type=click.Path(path_type=Path),
    help="write the summary as the markdown table of docs/performance.md",
)
@library_errors
def accuracy(
    json_path: Path | None,
    quick: bool,
    seeds: int,
    duration: float,
    estimators: str,
    excitations: str,
    cases: str | None,
    noise_levels: str | None,
    online_parameters: str,
    peer: bool,
    markdown_path: Path | None,
) -> None:
    """Online estimate vs batch least squares on the same data (UR5 6-D, Panda 3-D)."""
    from adaptkin.apps.accuracy import (
        ACCURACY_CASES,
        NOISE_LEVELS,
        accuracy_markdown,
        accuracy_study,
        accuracy_table,
        summarise,
    )

    names = tuple(e.strip() for e in estimators.split(",") if e.strip())
    kinds = tuple(e.strip() for e in excitations.split(",") if e.strip())
    chosen = ACCURACY_CASES if cases is None else tuple(c.strip() for c in cases.split(","))
    from adaptkin.arms.cases import GEOMETRIC_CASES

    if given_on_command_line("online_parameters") and not set(chosen) & set(GEOMETRIC_CASES):
        raise InvalidArgument(
            "--online-parameters", "chooses what the full model's controller estimates: add a "
            f"full-model case to --cases ({', '.join(GEOMETRIC_CASES)})"
        )  # fmt: skip
    parsed = parse_floats(noise_levels, "--noise-levels")
    levels = NOISE_LEVELS if parsed is None else tuple(float(v) * 1e-3 for v in parsed)
    if peer:  # the extras first: not three minutes of runs, then an ImportError
        from adaptkin.apps.peer import require_peer

        require_peer()
    with stages("accuracy") as stage:
        if quick:
            rows = accuracy_study(
                chosen, (0.0, 1e-4), seeds=(0,), duration=2.0, rate=500.0, estimators=names,
                excitations=kinds, progress=stage, online_parameters=online_parameters,
            )  # fmt: skip
        else:
            rows = accuracy_study(
                chosen, levels, seeds=tuple(range(seeds)), duration=duration, estimators=names,
                excitations=kinds, progress=stage, online_parameters=online_parameters,
            )  # fmt: skip
    summary = summarise(rows)
    console.print(accuracy_table(summary), width=max(console.width, 160))
    output: dict[str, Any] = {"runs": rows, "summary": summary}
    if peer:
        from adaptkin.apps.peer import peer_study

        if json_path is not None:  # partial results, kept if the comparison fails
            _write_json(json_path, output)
            console.print(f"wrote {json_path} (without the FIGAROH comparison, which follows)")
        with stages("accuracy --peer") as stage:
            output["peer"] = peer_study(seeds=(0,) if quick else tuple(range(seeds)),
                                        progress=stage)  # fmt: skip
        for row in output["peer"]:
            console.print(
                f"UR5, {row['postures']} static postures, noise {row['noise_mm']:.2f} mm, seed "
                f"{row['seed']}: held-out RMS FIGAROH {row['heldout_rms_figaroh_mm']:.4f} mm in "
                f"{row['figaroh_s']:.2f} s, adaptkin batch "
                f"{row['heldout_rms_adaptkin_batch_mm']:.4f} mm in {row['adaptkin_batch_s']:.3f} s"
            )
    if json_path is not None:
        _write_json(json_path, output)
        console.print(f"wrote {json_path}")
    if markdown_path is not None:
        markdown_path.parent.mkdir(parents=True, exist_ok=True)
        markdown_path.write_text(accuracy_markdown(summary))
        console.print(f"wrote {markdown_path}")
