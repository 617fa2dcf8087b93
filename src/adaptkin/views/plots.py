"""The paper's figures for any run, plus the history stack's excitation.

Imported only when plots are asked for: the core never imports matplotlib. Figures:

1. ``tracking_error``: task-space tracking error ``e(t)`` [m] (paper Fig. 1);
2. ``control_input``: joint-velocity command ``tau(t)`` [rad/s] (Fig. 2);
3. ``parameter_estimates``: ``phihat(t)`` against the true values [m] (Fig. 3);
4. ``parameter_errors``: ``|phihat - phi|`` [m] on a log scale (Fig. 4);
5. ``stack_excitation``: ``lambda_min(sum_i W_i^T W_i)`` of the history stack.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.sim.run_result import RunResult

#: File formats :func:`plot_run` writes (matplotlib back-end names).
FORMATS = ("png", "svg", "pdf")

FIGURES = (
    "tracking_error",
    "control_input",
    "parameter_estimates",
    "parameter_errors",
    "stack_excitation",
)


def _pyplot():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _figure(result: RunResult, name: str):  # type: ignore[no-untyped-def]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=120)
    t = result.t
    if name == "tracking_error":
        for k, axis in enumerate(result.axes or [str(i) for i in range(result.e.shape[1])]):
            ax.plot(t, result.e[:, k], label=f"$e_{{{axis}}}$")
        ax.set_ylabel("tracking error e [m]")
        ax.set_title("Task-space tracking error")
    elif name == "control_input":
        for k, joint in enumerate(result.joints or [str(i) for i in range(result.tau.shape[1])]):
            ax.plot(t, result.tau[:, k], label=f"$\\tau$ {joint}")
        ax.set_ylabel("joint velocity command τ [rad/s]")
        ax.set_title("Control input")
    elif name == "parameter_estimates":
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for k, pname in enumerate(result.param_names):
            color = colors[k % len(colors)]
            ax.plot(t, result.phi_hat[:, k], color=color, label=f"{pname} estimate")
            if np.isfinite(result.phi_true[k]):
                ax.axhline(
                    result.phi_true[k],
                    color=color,
                    linestyle="--",
                    linewidth=1,
                    label=f"{pname} true",
                )
        ax.set_ylabel("origin component $\\hat\\phi$ [m]")
        ax.set_title("Parameter estimates")
    elif name == "parameter_errors":
        error = np.abs(result.phi_error)
        for k, pname in enumerate(result.param_names):
            ax.semilogy(t, np.where(error[:, k] > 0, error[:, k], np.nan), label=pname)
        ax.set_ylabel("$|\\hat\\phi - \\phi|$ [m]")
        ax.set_title("Parameter estimation errors")
    elif name == "stack_excitation":
        # an empty or rank-deficient stack has lambda_min = 0: left out of the log plot
        lam = np.where(result.lambda_min > 0, result.lambda_min, np.nan)
        ax.semilogy(t, lam, label="$\\lambda_{min}(\\sum_i W_i^T W_i)$")
        ax.set_ylabel("$\\lambda_{min}$ of the stack [-] ($W_i$ in m/m)")
        ax.set_title("History-stack excitation")
    else:
        raise InvalidArgument("figures", f"unknown figure {name!r}; valid: {', '.join(FIGURES)}")
    ax.set_xlabel("time $t$ [s]")
    ax.xaxis.label.set_size(11)
    ax.yaxis.label.set_size(11)
    ax.grid(True, alpha=0.3)
    if len(ax.get_legend_handles_labels()[0]) <= 12:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def plot_run(
    result: RunResult,
    out_dir: str | Path,
    formats: Sequence[str] = ("png",),
    figures: Sequence[str] = FIGURES,
) -> list[Path]:
    """Write the figures of a run into ``out_dir``.

    Args:
        result: A finished run.
        out_dir: Output folder (created).
        formats: File formats among :data:`FORMATS`, e.g. ``("png", "svg")``.
        figures: Which figures (names in :data:`FIGURES`).

    Returns:
        The written files.

    Raises:
        InvalidArgument: An unknown format or figure name.
    """
    for fmt in formats:
        if fmt not in FORMATS:
            raise InvalidArgument("formats", f"unknown format {fmt!r}; valid: {', '.join(FORMATS)}")
    for name in figures:
        if name not in FIGURES:
            raise InvalidArgument(
                "figures", f"unknown figure {name!r}; valid: {', '.join(FIGURES)}"
            )
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in figures:
        fig = _figure(result, name)
        for fmt in formats:
            path = out / f"{name}.{fmt}"
            fig.savefig(path)
            written.append(path)
        plt.close(fig)
    return written
