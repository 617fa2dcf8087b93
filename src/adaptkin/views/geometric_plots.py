r"""The figures of a full-model run (``simulate --model offsets|full``).

Imported only when plots are asked for (matplotlib). From the run's record as
:func:`~adaptkin.views.geometric_run.geometric_run_result` fills it:

1. ``tracking_error``: ``|e_k(t)|`` per axis and its norm, position [m] and orientation [rad]
   apart (paper Fig. 1, :func:`adaptkin.views.plots.plot_run`'s own figure);
2. ``control_input``: the joint-velocity command ``tau(t)`` [rad/s] (Fig. 2, likewise);
3. ``parameter_errors``: the estimate's error per kind of parameter (Fig. 4 for the full
   model): ``||theta_hat_G(t) - theta_true_G||`` over each group ``G`` of the vector, the kinds
   of :mod:`adaptkin.model.geometry_parameters` split by unit (translations, base translation,
   marker, prismatic offsets [m] on the upper axes; rotations, revolute offsets, base rotation
   [rad] on the lower axes), and the norm over all of each unit in black, on log scales;
4. ``prediction_error`` (with held-out configurations): the RMS distance [m] between the marker
   the estimate ``theta_hat(t)`` predicts and the true arm's, over those configurations
   (:func:`adaptkin.calibration.geometric_validation.held_out_rms`, the figure ``summary.json``
   reports at the end as ``held_out_rms_m.online``), at :data:`PREDICTION_TIMES` times of the
   run, on a log scale.

A parameter the data leave dependent (a combination of others, or one held at its start on a
tree) need not reach its true value: its group's error stays where the motion leaves it, while
the tracking error and the held-out prediction (figure 4) converge.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.sim.run_result import RunResult
from adaptkin.views.plots import outside_legend, plot_run, pyplot

__all__ = ["GEOMETRIC_FIGURES", "PREDICTION_TIMES", "parameter_groups", "plot_geometric_run"]

#: The figures :func:`plot_geometric_run` writes (the last with held-out configurations only).
GEOMETRIC_FIGURES = ("tracking_error", "control_input", "parameter_errors", "prediction_error")
#: Times of the run at which ``prediction_error`` is evaluated (evenly spaced samples).
PREDICTION_TIMES = 60

_KIND_LABELS = {
    "translation": "origin translations",
    "rotation": "origin rotations",
    "offset": "joint offsets",
    "base": "base",
    "marker": "marker",
}


def parameter_groups(geometry: GeometricModel) -> dict[str, dict[str, list[int]]]:
    """Columns of ``theta`` by unit, then by kind: ``{"m": {label: [k, ...]}, "rad": {...}}``.

    The base's translation and rotation fall under ``m`` and ``rad``; a prismatic joint's
    offset under ``m``.
    """
    groups: dict[str, dict[str, list[int]]] = {"m": {}, "rad": {}}
    for k, parameter in enumerate(geometry.parameters):
        label = _KIND_LABELS.get(parameter.kind, parameter.kind)
        if parameter.kind == "base":
            label += " translation" if parameter.unit == "m" else " rotation"
        groups[parameter.unit].setdefault(label, []).append(k)
    return {unit: kinds for unit, kinds in groups.items() if kinds}


def _parameter_errors(result: RunResult, geometry: GeometricModel):  # type: ignore[no-untyped-def]
    plt = pyplot()
    groups = parameter_groups(geometry)
    fig, axes = plt.subplots(len(groups), 1, figsize=(7.5, 2.2 + 2.0 * len(groups)), dpi=120,
                             sharex=True, layout="constrained", squeeze=False)  # fmt: skip
    error = result.phi_hat - result.phi_true
    names = {"m": "length error [m]", "rad": "angle error [rad]"}
    for ax, (unit, kinds) in zip(axes[:, 0], groups.items(), strict=True):
        columns: list[int] = []
        for label, cols in kinds.items():
            columns += cols
            norm = np.linalg.norm(error[:, cols], axis=1)
            ax.semilogy(result.t, np.where(norm > 0, norm, np.nan), linewidth=1.0,
                        label=f"{label} ({len(cols)})")  # fmt: skip
        total = np.linalg.norm(error[:, columns], axis=1)
        ax.semilogy(result.t, np.where(total > 0, total, np.nan), color="black", linewidth=1.4,
                    label=f"all, final {total[-1]:.2g} {unit}")  # fmt: skip
        ax.set_ylabel(names[unit])
        ax.grid(True, which="both", alpha=0.3)
        outside_legend(ax, "$\\|\\hat\\theta - \\theta\\|$ per kind")
    axes[0, 0].set_title("Parameter estimation errors (full geometric model)")
    axes[-1, 0].set_xlabel("time $t$ [s]")
    return fig


def _prediction_error(result: RunResult, geometry: GeometricModel, held_out_q: np.ndarray):  # type: ignore[no-untyped-def]
    from adaptkin.calibration.geometric_validation import held_out_rms

    plt = pyplot()
    idx = np.unique(np.linspace(0, len(result.t) - 1, PREDICTION_TIMES).round().astype(int))
    rms = np.array([held_out_rms(geometry, result.phi_hat[k], result.phi_true, held_out_q)
                    for k in idx])  # fmt: skip
    fig, ax = plt.subplots(figsize=(7.5, 4.0), dpi=120, layout="constrained")
    ax.semilogy(result.t[idx], np.where(rms > 0, rms, np.nan), marker=".", color="black",
                label=f"final {rms[-1]:.2g} m")  # fmt: skip
    ax.set_ylabel("held-out RMS of the marker [m]")
    ax.set_xlabel("time $t$ [s]")
    ax.set_title(f"Prediction error of the estimate ({len(held_out_q)} held-out configurations)")
    ax.grid(True, which="both", alpha=0.3)
    outside_legend(ax)
    return fig


def plot_geometric_run(
    result: RunResult,
    geometry: GeometricModel,
    out_dir: str | Path,
    formats: Sequence[str] = ("png",),
    held_out_q: np.ndarray | None = None,
) -> list[Path]:
    """Write the figures (module docstring) of a full-model run into ``out_dir``.

    Args:
        result: The run's record (:func:`~adaptkin.views.geometric_run.geometric_run_result`).
        geometry: The model whose parameters ``result.phi_hat`` holds (kinds and units).
        out_dir: Output folder (created).
        formats: File formats among :data:`adaptkin.views.plots.FORMATS`.
        held_out_q: Held-out configurations (N, nq) of ``prediction_error`` (e.g.
            ``GeometricSimulation.held_out_q``); None leaves that figure out.

    Returns:
        The written files.

    Raises:
        InvalidArgument: An unknown format, or a record of another model.
    """
    if result.phi_hat.shape[1] != geometry.size:
        raise InvalidArgument(
            "result", f"holds {result.phi_hat.shape[1]} parameters, the model {geometry.size}"
        )
    written = plot_run(result, out_dir, formats, figures=("tracking_error", "control_input"))
    plt = pyplot()
    figures = [("parameter_errors", _parameter_errors(result, geometry))]
    if held_out_q is not None:
        figures.append(("prediction_error", _prediction_error(result, geometry, held_out_q)))
    for name, fig in figures:
        for fmt in formats:  # plot_run checked them against FORMATS
            path = Path(out_dir) / f"{name}.{fmt}"
            fig.savefig(path)
            written.append(path)
        plt.close(fig)
    return written
