"""Output for people and pipes: whole names, JSON, meaningful ratios, progress, extras first."""

from __future__ import annotations

import json
import sys

from click.testing import CliRunner

from adaptkin.apps.cli import main
from adaptkin.model.catalogue import robot_names


def test_robots_json_lists_every_arm_with_what_a_user_types() -> None:
    done = CliRunner().invoke(main, ["robots", "--json"])
    assert done.exit_code == 0, done.output
    entries = json.loads(done.output)
    assert [e["name"] for e in entries] == robot_names()
    ur5 = next(e for e in entries if e["name"] == "ur5")
    assert ur5["default_frame"] == "tool0" and "wrist_3_joint" in ur5["joints"]


def test_tables_keep_long_names_whole_on_a_narrow_console(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    from rich.console import Console

    import adaptkin.apps.cli_common as common

    monkeypatch.setattr(common, "console", Console(width=60, force_terminal=False))
    monkeypatch.setattr("adaptkin.apps.cli_robots.console", common.console)
    done = CliRunner().invoke(main, ["identifiability", "--robot", "ur5", "--samples", "40"])
    assert done.exit_code == 0, done.output
    assert "…" not in done.output
    # folded, not cut: the name's pieces follow each other in the table's column
    text = "".join(line.strip("│ ").strip() for line in done.output.splitlines())
    assert "wrist_3_link-tool0_fixed_joint.x" in text


def fake_summary(noise_mm: float, ratio: float) -> dict:  # type: ignore[type-arg]
    return {
        "case": "ur5_pose6", "estimator": "sum", "noise_mm": noise_mm, "seeds": 2,
        "param_error_online_m": 1e-12, "param_error_batch_m": 1e-24,
        "param_error_ratio": ratio, "heldout_rms_online_mm": 1e-9,
        "heldout_rms_batch_mm": 0.0, "heldout_rms_ratio": float("nan"),
        "time_within_0.1mm_s": float("nan"), "time_within_0.1mm_s_max": float("nan"),
        "seeds_within_0.1mm": 0, "batch_wall_s": 0.1,
    }  # fmt: skip


def test_meaningless_ratios_print_a_dash_and_never_reached_prints_never() -> None:
    from rich.console import Console

    from adaptkin.apps.accuracy import accuracy_markdown, accuracy_table

    rows = [fake_summary(0.0, 5266201373961.05), fake_summary(0.1, float("nan"))]
    console = Console(width=300, record=True)
    console.print(accuracy_table(rows))
    markdown = accuracy_markdown(rows)
    for text in (console.export_text(), markdown):
        assert "5266201373961" not in text and "nan" not in text.lower()
        assert "never" in text
    header = [c.strip() for c in markdown.splitlines()[0].strip("|").split("|")]
    ratios = [k for k, title in enumerate(header) if title == "ratio"]
    assert len(ratios) == 2, header
    for line in markdown.splitlines()[2:]:  # both ratios of both rows: "-"
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert all(cells[k] == "-" for k in ratios), cells


def test_bench_reports_each_stage_on_stderr_when_piped() -> None:
    done = CliRunner().invoke(main, ["bench", "--quick", "--cases", "paper_2link", "--no-memory"])
    assert done.exit_code == 0, done.output
    assert "bench: 1/1 paper_2link" in done.stderr and "bench: done in" in done.stderr
    assert "bench: 1/1" not in done.stdout  # stdout stays the table


def test_accuracy_peer_checks_its_extras_before_any_run(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import adaptkin.apps.accuracy as accuracy

    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas -> ImportError
    ran = []
    monkeypatch.setattr(accuracy, "accuracy_run", lambda *args: ran.append(args))
    done = CliRunner().invoke(main, ["accuracy", "--quick", "--peer"])
    assert done.exit_code == 2, done.output
    assert "pandas" in done.output and "pip install" in done.output
    assert not ran


def test_accuracy_saves_its_runs_before_the_comparison(monkeypatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import adaptkin.apps.peer as peer

    def failing(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise RuntimeError("FIGAROH died")

    monkeypatch.setattr(peer, "peer_study", failing)
    out = tmp_path / "accuracy.json"
    done = CliRunner().invoke(
        main, ["accuracy", "--quick", "--estimators", "sum", "--peer", "--json", str(out)]
    )
    assert isinstance(done.exception, RuntimeError)
    saved = json.loads(out.read_text())
    assert saved["runs"] and "peer" not in saved
    assert "accuracy: 1/4 ur5_pose6 sum" in done.stderr


def test_a_piped_simulation_prints_its_progress_lines(tmp_path) -> None:  # type: ignore[no-untyped-def]
    done = CliRunner().invoke(
        main, ["paper", "--duration", "0.2", "--rate", "200", "--no-plots", "--out", str(tmp_path)]
    )
    assert done.exit_code == 0, done.output
    assert "simulating: 0%" in done.stderr and "simulating: 100%" in done.stderr


def test_help_lists_the_paper_command_with_a_whole_sentence() -> None:
    done = CliRunner().invoke(main, ["--help"])
    line = next(x for x in done.output.splitlines() if x.strip().startswith("paper "))
    assert line.rstrip().endswith("(its Section V).")


def test_what_the_docs_commands_write_is_ignored_by_git() -> None:
    import re
    import shutil
    import subprocess
    from pathlib import Path

    import pytest

    root = Path(__file__).resolve().parents[2]
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    written = set()
    for page in pages:
        for match in re.finditer(r"--(?:out|json|markdown) ([\w./$-]+)", page.read_text()):
            path = match.group(1).replace("$i", "0")  # a loop's files: new-$i.json
            # absolute paths (/tmp/...) write outside the checkout
            if not path.startswith(("docs/", "DIR", "D", "$", "/")):
                written.add(path.rstrip("/."))
    assert written
    for path in sorted(written):
        done = subprocess.run(["git", "check-ignore", "-q", path], cwd=root)
        assert done.returncode == 0, f"{path} (written by a command in the docs) is not ignored"
