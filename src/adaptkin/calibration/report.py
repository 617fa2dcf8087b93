"""Report of an identification from a log: ``estimates.npz``, ``results.json``, calibrated URDFs
and ``report.md``.

``estimates.npz`` holds the streaming history (``t`` [s], ``phi_hat`` [m], ``lambda_min``) and both
batch fits with their standard deviations [m]; ``results.json`` is
:meth:`~adaptkin.calibration.log_identification.Identification.summary` with the task and the
held-out validation (RMS and max [m] per model,
:func:`~adaptkin.calibration.log_validation.validate_on_log`); ``calibrated.urdf`` carries
the batch fit on absolute positions and ``calibrated_streaming.urdf`` the completed streaming
estimate; ``report.md`` is :func:`report_text` (lengths in [mm] there).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from adaptkin.calibration.log_identification import Identification
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task

__all__ = ["report_text", "write_identification"]


def write_identification(
    ident: Identification,
    robot: Robot,
    task: Task,
    out: Path,
    urdf_source: Path | None,
    validation: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """Write ``estimates.npz``, ``results.json``, ``calibrated.urdf`` and ``report.md``.

    Returns:
        The dict written as ``results.json``.
    """
    out.mkdir(parents=True, exist_ok=True)
    parameters = ident.parameters
    np.savez_compressed(
        out / "estimates.npz",
        t=ident.times,
        phi_hat=ident.phi_history,
        lambda_min=ident.lambda_history,
        param_names=np.array(parameters.names, dtype=str),
        phi_batch_absolute=ident.absolute_fit.phi,
        std_batch_absolute=ident.absolute_fit.std,
        phi_batch_windows=ident.windows_fit.phi,
        std_batch_windows=ident.windows_fit.std,
    )
    summary = ident.summary()
    summary["frame"], summary["axes"], summary["joints"] = task.frame, task.axes, task.joints
    if validation is not None:
        summary["validation"] = validation
    if urdf_source is not None:
        from adaptkin.calibration.urdf_export import write_calibrated_urdf

        for name, phi in (
            ("calibrated.urdf", ident.calibrated),
            ("calibrated_streaming.urdf", ident.streaming_completed),
        ):
            model = parameters.apply(robot, phi).model
            origins = {j: [float(v) for v in xyz] for j, xyz in parameters.origins(model).items()}
            write_calibrated_urdf(urdf_source, out / name, origins)
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    (out / "report.md").write_text(report_text(ident, summary))
    return summary


def report_text(ident: Identification, summary: dict[str, Any]) -> str:
    """A markdown report of an identification."""
    a, w = ident.absolute_fit, ident.windows_fit
    names = ident.parameters.names
    lines = [
        "# adaptkin identification report",
        "",
        f"Frame `{summary['frame']}`, axes {','.join(summary['axes'])}, joints "
        f"{', '.join(summary['joints'])}.",
        f"{ident.samples} samples, {ident.missing} without measurement; "
        f"{int((~a.keep).sum())} rejected as outliers by the absolute fit (> 5 MAD).",
        f"Windows: {ident.estimator.candidate_count} candidates, "
        f"{ident.estimator.gate.rejected} rejected by the stack's gate, "
        f"{int((~w.keep).sum())} by the batch window fit; stack holds "
        f"{len(ident.estimator.stack)} points.",
        f"Determined directions: {a.rank} of {len(names)} from absolute positions, {w.rank} "
        "from window differences.",
        f"Residual std: {a.sigma * 1e3:.4f} mm (positions), "
        + (f"{w.sigma * 1e3:.4f} mm (windows)." if np.isfinite(w.sigma) else "n/a (no window)."),
        "",
        "| parameter | nominal [m] | calibrated [m] | std [mm] | streaming [m] | status |",
        "|---|---:|---:|---:|---:|---|",
    ]
    status = ident.status(a)
    for k, name in enumerate(names):
        lines.append(
            f"| {name} | {ident.parameters.nominal[k]:.6f} | {a.phi[k]:.6f} | "
            f"{a.std[k] * 1e3:.4f} | {ident.streaming_completed[k]:.6f} | {status[k]} |"
        )
    lines += [
        "",
        "Calibrated = robust batch least squares on absolute positions (`calibrated.urdf`); "
        "streaming = the learning law alone over the log, on the directions the windows "
        "determine, completed by the absolute fit where only absolute positions see "
        "(`calibrated_streaming.urdf`). Parameters marked *combination* are determined only "
        "together with others: their values are the minimum-change solution, and the std is "
        "that of this solution.",
        "",
        f"Streaming vs batch (windows), determined parameters: max |difference| / combined std "
        f"= {summary['agreement_max_z']:.2f}.",
    ]
    if ident.warnings:
        lines += ["", "## Warnings", ""]
        lines += [f"- {w}" for w in ident.warnings]
    if ident.off_branch:
        lines += [
            "",
            "## Other branches moved",
            "",
            "The calibrated model moves these end links off the measured chain (parameters "
            "shared with other branches of the tree carry identified combinations; every joint "
            "at random configurations):",
            "",
        ]
        lines += [f"- {m.line()}" for m in ident.off_branch]
    if ident.hints:
        lines += ["", "## Not determined on their own", ""]
        lines += [f"- `{n}`: {h}" for n, h in ident.hints.items()]
    if "validation" in summary:
        lines += [
            "",
            "## Held-out validation",
            "",
            "| model | RMS [mm] | max [mm] |",
            "|---|---:|---:|",
        ]
        for model, v in summary["validation"].items():
            lines.append(f"| {model} | {v['rms'] * 1e3:.4f} | {v['max'] * 1e3:.4f} |")
    return "\n".join(lines) + "\n"
