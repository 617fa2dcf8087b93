"""The paper's figures and lambda_min: every figure in PNG and SVG, labelled with units."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.presets import paper_experiment


@pytest.fixture(scope="module")
def result():
    return paper_experiment(duration=0.5, rate=200.0).run()


def test_every_figure_is_written_as_png_and_svg(result, tmp_path):
    from adaptkin.views.plots import FIGURES, plot_run

    written = plot_run(result, tmp_path, formats=("png", "svg"))
    assert sorted(p.name for p in written) == sorted(
        f"{name}.{fmt}" for name in FIGURES for fmt in ("png", "svg")
    )
    for path in written:
        data = path.read_bytes()
        if path.suffix == ".png":
            assert data.startswith(b"\x89PNG")
        else:
            assert b"<svg" in data[:2000]


def test_axis_labels_carry_units(result):
    import matplotlib.pyplot as plt

    from adaptkin.views.plots import FIGURES, _figure

    for name in FIGURES:
        fig = _figure(result, name)
        ax = fig.axes[0]
        assert ax.get_xlabel() == "time $t$ [s]"
        assert re.search(r"\[[^\]]+\]", ax.get_ylabel()), (name, ax.get_ylabel())
        assert ax.get_title()
        plt.close(fig)


def test_log_plots_leave_out_zeros_instead_of_clamping(result):
    import matplotlib.pyplot as plt

    from adaptkin.views.plots import _figure

    assert result.lambda_min[0] == 0.0  # the stack starts empty
    fig = _figure(result, "stack_excitation")
    y = fig.axes[0].lines[0].get_ydata()
    assert np.isnan(y[0]) and np.nanmin(y) > 0
    assert fig.axes[0].get_ylim()[0] > 1e-12  # the axis is not stretched to a floor value
    plt.close(fig)


def test_unknown_format_or_figure_is_rejected(result, tmp_path):
    from adaptkin.views.plots import plot_run

    with pytest.raises(InvalidArgument, match="svg"):
        plot_run(result, tmp_path, formats=("gif",))
    with pytest.raises(InvalidArgument, match="tracking_error"):
        plot_run(result, tmp_path, figures=("nope",))
    assert not list(tmp_path.iterdir())


def test_cli_svg_flag_writes_svg(tmp_path):
    from click.testing import CliRunner

    from adaptkin.apps.cli import main

    done = CliRunner().invoke(
        main, ["paper", "--duration", "0.2", "--rate", "200", "--svg", "--out", str(tmp_path)]
    )
    assert done.exit_code == 0, done.output
    assert (tmp_path / "stack_excitation.svg").is_file()
    assert (tmp_path / "tracking_error.png").is_file()


def test_core_does_not_import_matplotlib():
    code = (
        "import sys, adaptkin, adaptkin.apps.cli, adaptkin.sim.experiment, adaptkin.views\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
        "assert 'meshcat' not in sys.modules, 'meshcat imported'\n"
    )
    src = Path(__file__).resolve().parents[2] / "src"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={"PYTHONPATH": str(src)}
    )
    assert done.returncode == 0, done.stderr
