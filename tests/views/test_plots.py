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


def pose_result(information: str):  # type: ignore[no-untyped-def]
    """A hand-made pose run: position error 1e-4 m, orientation error 2e-3 rad at the end."""
    from adaptkin.sim.run_result import RunResult

    K, t = 50, np.linspace(0.0, 1.0, 50)
    decay = np.exp(-5 * t)[:, None]
    e = np.hstack([1e-4 + 1e-2 * decay * np.ones((K, 3)), 2e-3 + 0 * decay * np.ones((K, 3))])
    e[-1] = [1e-4, 0, 0, 2e-3, 0, 0]
    p = 12
    return RunResult(
        t=t, x=np.zeros((K, 6)), x_desired=np.zeros((K, 6)), e=e, tau=np.zeros((K, 6)),
        q=np.zeros((K, 6)), phi_hat=np.outer(decay[:, 0], np.arange(1.0, p + 1)) * 1e-3,
        phi_true=np.zeros(p), phi_initial=np.arange(1.0, p + 1) * 1e-3,
        param_names=[f"j{k}.x" for k in range(p)], lambda_min=np.linspace(0, 1, K),
        sigma_min=np.ones(K), axes=["x", "y", "z", "rx", "ry", "rz"],
        joints=[f"j{k}" for k in range(6)], frame="tool", information=information,
    )  # fmt: skip


def test_position_and_orientation_errors_stay_apart():
    result = pose_result("sum")
    assert result.position_error_norm[-1] == pytest.approx(1e-4)
    assert result.orientation_error_norm[-1] == pytest.approx(2e-3)
    summary = result.summary()
    assert summary["tracking_error_final_position_m"] == pytest.approx(1e-4)
    assert summary["tracking_error_final_orientation_rad"] == pytest.approx(2e-3)
    assert "tracking_error_final" not in summary
    assert "1.00e-04 m" in result.final_error_text() and "2.00e-03 rad" in result.final_error_text()


def test_tracking_error_plots_metres_and_radians_on_two_log_axes():
    import matplotlib.pyplot as plt

    from adaptkin.views.plots import _figure

    fig = _figure(pose_result("sum"), "tracking_error")
    position, orientation = fig.axes[:2]
    assert "[m]" in position.get_ylabel() and "[rad]" in orientation.get_ylabel()
    assert position.get_yscale() == orientation.get_yscale() == "log"
    assert position.get_ylim()[0] <= 1e-4  # the floor is in view
    plt.close(fig)


def test_stack_excitation_title_names_the_estimator_used():
    import matplotlib.pyplot as plt

    from adaptkin.views.plots import _figure

    for information, word in (("sum", "information sum"), ("stack", "history stack")):
        fig = _figure(pose_result(information), "stack_excitation")
        assert word in fig.axes[0].get_title()
        plt.close(fig)


def test_many_parameters_get_a_legend_naming_the_largest_outside_the_data():
    import matplotlib.pyplot as plt

    from adaptkin.views.plots import MAX_LABELLED, _figure

    fig = _figure(pose_result("sum"), "parameter_errors")
    legend = fig.axes[0].get_legend()
    names = [text.get_text() for text in legend.get_texts()]
    assert len(names) == MAX_LABELLED + 1 and "j11.x" in names and "j0.x" not in names
    fig.canvas.draw()
    box = legend.get_window_extent()
    assert box.x0 >= fig.axes[0].get_window_extent().x1  # right of the axes, not over the data
    plt.close(fig)
