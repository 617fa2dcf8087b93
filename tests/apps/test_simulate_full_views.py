"""``simulate --model full`` writes its figures and scenes, and refuses what it cannot honour."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from adaptkin.apps.cli import main

SHORT = ["simulate", "--robot", "ur5", "--model", "full", "--duration", "1", "--rate", "250"]


def test_simulate_model_full_writes_figures_html_and_still(tmp_path) -> None:
    pytest.importorskip("meshcat")
    pytest.importorskip("matplotlib")
    from adaptkin.views import find_browser

    still = [] if find_browser() is None else ["--still", "0.5"]
    out, html = tmp_path / "out", tmp_path / "page" / "scene.html"
    done = CliRunner().invoke(main, [*SHORT, "--base", "--svg", "--html", str(html),
                                     "--error-scale", "20", *still, "--out", str(out)])  # fmt: skip
    assert done.exit_code == 0, done.output
    figures = ["tracking_error", "control_input", "parameter_errors", "prediction_error"]
    for name in figures:
        for fmt in ("png", "svg"):
            assert (out / f"{name}.{fmt}").stat().st_size > 1000, f"{name}.{fmt}"
            assert f"{name}.{fmt}" in done.output
    page = html.read_text()
    assert "estimate (ghost, its base pose and marker), error x 20" in page
    assert "ghost error &times; 20" in page
    if still:
        assert (out / "scene.png").stat().st_size > 1000
        # the console wraps long lines (a long tmp path): compare without the whitespace
        assert "scene.png(t=0.500s)" in "".join(done.output.split())
    else:
        pytest.skip("no headless Chromium: --still not tried")


def test_simulate_model_full_without_plots_writes_no_figure(tmp_path) -> None:
    out = tmp_path / "out"
    done = CliRunner().invoke(main, [*SHORT, "--model", "offsets", "--no-plots", "--out",
                                     str(out)])  # fmt: skip
    assert done.exit_code == 0, done.output
    assert not list(out.glob("*.png")) and (out / "run.npz").is_file()


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--q0", "0,0,0,0,0,0"),
        ("--bounds", "-0.1:0.1"),
        ("--information", "stack"),
        ("--trajectory", "paper"),
        ("--true-urdf", "true.urdf"),
        ("--paper-stack", None),
        ("--window", "0.02"),
        ("--record-rate", "100"),
    ],
)
def test_simulate_model_full_refuses_the_translation_options(tmp_path, option, value) -> None:
    out = tmp_path / "out"
    given = [option] if value is None else [option, value]
    done = CliRunner().invoke(main, [*SHORT, *given, "--out", str(out)])
    assert done.exit_code == 2, done.output
    assert f"InvalidArgument: {option}:" in done.output, done.output
    assert not out.exists()  # refused before anything was written


def test_simulate_model_full_checks_still_before_the_run(tmp_path) -> None:
    pytest.importorskip("meshcat")
    out = tmp_path / "out"
    done = CliRunner().invoke(main, [*SHORT, "--still", "5", "--out", str(out)])
    assert done.exit_code == 2, done.output
    assert "--still" in done.output and "run.npz" not in done.output
