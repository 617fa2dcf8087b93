"""The paper's figures for any run, plus the history stack's excitation.

Imported only when plots are asked for: the core never imports matplotlib. Figures:

1. ``tracking_error``: task-space tracking error ``|e_k(t)|`` per axis and its norm on a log
   scale (paper Fig. 1), position [m] and orientation [rad] on their own axes;
2. ``control_input``: joint-velocity command ``tau(t)`` [rad/s] (Fig. 2);
3. ``parameter_estimates``: ``phihat(t)`` against the true values [m] (Fig. 3);
4. ``parameter_errors``: ``|phihat - phi|`` [m] on a log scale (Fig. 4);
5. ``stack_excitation``: ``lambda_min(sum_i W_i^T W_i)`` of the estimator's learning term (the
   history stack or the information sum, as the run's ``information`` says).

Legends stand right of the axes, never over the data; with more than :data:`MAX_LABELLED`
parameters only those that moved most (estimates) or erred most at the start (errors) are named,
the others drawn in grey.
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


def pyplot():  # type: ignore[no-untyped-def]
    """``matplotlib.pyplot`` on the Agg back-end, imported at the call (never at import)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


#: Lines a legend names one by one; beyond it, only the largest are named.
MAX_LABELLED = 8


def outside_legend(ax, title: str | None = None) -> None:  # type: ignore[no-untyped-def]
    """A legend right of the axes, never over the data."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, title=title,
                  title_fontsize=8, frameon=False)  # fmt: skip


def _largest(values: np.ndarray) -> set[int]:
    """Indices of the :data:`MAX_LABELLED` largest finite values (all if that many or fewer)."""
    if values.size <= MAX_LABELLED:
        return set(range(values.size))
    order = np.argsort(-np.nan_to_num(values, nan=-np.inf))
    return {int(k) for k in order[:MAX_LABELLED]}


#: Colour of the lines a legend does not name.
_OTHERS = "0.82"


def _legend_title(ax, result: RunResult, named: set[int], what: str) -> str | None:  # type: ignore[no-untyped-def]
    """The legend's title when only some parameters are named (and a grey entry for the rest)."""
    p = len(result.param_names)
    if len(named) == p:
        return None
    ax.plot([], [], color=_OTHERS, label=f"the {p - len(named)} others")
    return f"the {len(named)} of {p} {what}"


def _tracking_error(result: RunResult):  # type: ignore[no-untyped-def]
    """Position [m] and orientation [rad] on their own log axes: ``|e_k|`` per axis and the norm,
    so that the floor (e.g. 1e-4 m) shows."""
    plt = pyplot()
    groups = [
        (result.position_columns, "position |e| [m]", "m"),
        (result.orientation_columns, "orientation |e| [rad]", "rad"),
    ]
    groups = [g for g in groups if g[0].size]
    fig, axes = plt.subplots(len(groups), 1, figsize=(7.5, 2.2 + 2.0 * len(groups)), dpi=120,
                             sharex=True, layout="constrained", squeeze=False)  # fmt: skip
    names = result.axes or [str(i) for i in range(result.e.shape[1])]
    for ax, (columns, label, unit) in zip(axes[:, 0], groups, strict=True):
        for k in columns:
            value = np.abs(result.e[:, k])
            ax.semilogy(result.t, np.where(value > 0, value, np.nan), linewidth=0.7, alpha=0.7,
                        label=f"$|e_{{{names[k]}}}|$")  # fmt: skip
        norm = np.linalg.norm(result.e[:, columns], axis=1)
        ax.semilogy(result.t, np.where(norm > 0, norm, np.nan), color="black", linewidth=1.4,
                    label=f"norm, final {norm[-1]:.2g} {unit}")  # fmt: skip
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        outside_legend(ax)
    axes[0, 0].set_title("Task-space tracking error")
    axes[-1, 0].set_xlabel("time $t$ [s]")
    return fig


def _figure(result: RunResult, name: str):  # type: ignore[no-untyped-def]
    if name == "tracking_error":
        return _tracking_error(result)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.0), dpi=120, layout="constrained")
    t = result.t
    title = None
    if name == "control_input":
        for k, joint in enumerate(result.joints or [str(i) for i in range(result.tau.shape[1])]):
            ax.plot(t, result.tau[:, k], label=joint)
        ax.set_ylabel("joint velocity command τ [rad/s]")
        ax.set_title("Control input")
    elif name == "parameter_estimates":
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        change = np.abs(result.phi_hat[-1] - result.phi_hat[0])
        named = _largest(change)
        for k, pname in enumerate(result.param_names):
            color = colors[k % len(colors)] if k in named else _OTHERS
            label = pname if k in named else None
            ax.plot(t, result.phi_hat[:, k], color=color, label=label,
                    linewidth=1.2 if k in named else 0.7)  # fmt: skip
            if np.isfinite(result.phi_true[k]):
                ax.axhline(result.phi_true[k], color=color, linestyle="--", linewidth=0.8)
        ax.plot([], [], color="0.3", linestyle="--", linewidth=0.8, label="true (dashed)")
        ax.set_ylabel("origin component $\\hat\\phi$ [m]")
        ax.set_title("Parameter estimates")
        title = _legend_title(ax, result, named, "that moved most")
    elif name == "parameter_errors":
        error = np.abs(result.phi_error)
        named = _largest(error[0] if error.shape[0] else np.zeros(0))
        for k, pname in enumerate(result.param_names):
            ax.semilogy(t, np.where(error[:, k] > 0, error[:, k], np.nan),
                        label=pname if k in named else None,
                        color=None if k in named else _OTHERS,
                        linewidth=1.2 if k in named else 0.7)  # fmt: skip
        ax.set_ylabel("$|\\hat\\phi - \\phi|$ [m]")
        ax.set_title("Parameter estimation errors")
        title = _legend_title(ax, result, named, "largest at the start")
    elif name == "stack_excitation":
        # an empty or rank-deficient stack has lambda_min = 0: left out of the log plot
        lam = np.where(result.lambda_min > 0, result.lambda_min, np.nan)
        estimator = {
            "sum": "the information sum (every sample)",
            "stack": "the history stack",
        }.get(result.information, "the learning term")
        ax.semilogy(t, lam, label="$\\lambda_{min}(\\sum_i W_i^T W_i)$")
        ax.set_ylabel("$\\lambda_{min}$ [-] ($W_i$ in m/m)")
        ax.set_title(f"Excitation of {estimator}")
    else:
        raise InvalidArgument("figures", f"unknown figure {name!r}; valid: {', '.join(FIGURES)}")
    ax.set_xlabel("time $t$ [s]")
    ax.xaxis.label.set_size(11)
    ax.yaxis.label.set_size(11)
    ax.grid(True, alpha=0.3)
    outside_legend(ax, title)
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
    plt = pyplot()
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
