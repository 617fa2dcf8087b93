"""``report.html``: a calibration report on one self-contained page (no network, plots inline).

:func:`report_html` draws a :class:`adaptkin.calibration.report_data.CalibrationReport`: a
warning box when the held-out data move joints outside the ranges the calibration was learned
on, the residuals per sample before and after calibration (a log-scale figure, PNG inlined as
base64), the identified parameters or combinations with their standard deviations, the
identifiability summary, the cross-validated comparison of models and prior strengths (the full
geometric model's identification), the held-out error and the joint ranges learned on and
validated on. Lengths in [mm], angles in [rad] (changes in [mrad]). matplotlib is imported only
when a page is drawn.
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import numpy as np

from adaptkin.calibration.report_data import CalibrationReport

__all__ = ["report_html", "residual_figure_png", "write_report"]

_STYLE = """
body {font: 14px/1.45 sans-serif; margin: 24px auto; max-width: 1000px; color: #222}
h1 {font-size: 22px} h2 {font-size: 17px; margin-top: 28px}
table {border-collapse: collapse; margin: 8px 0} td, th {padding: 3px 10px; text-align: right}
th {background: #eee} td.name, th.name {text-align: left; font-family: monospace}
tr:nth-child(even) td {background: #f7f7f7}
.warning {background: #fff3cd; border-left: 6px solid #e8590c; padding: 8px 14px; margin: 12px 0}
.ok {background: #e6f4ea; border-left: 6px solid #2b8a3e; padding: 8px 14px; margin: 12px 0}
.outside td {color: #c92a2a; font-weight: bold}
"""


def residual_figure_png(report: CalibrationReport) -> bytes:
    """The residual per sample before and after calibration, log scale [mm], as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 3.4), dpi=110, layout="constrained")
    curves = (
        (report.residual_before, "nominal model", "0.55"),
        (report.residual_after, "calibrated model", "#e8590c"),
    )
    for values, label, color in curves:
        mm = np.asarray(values) * 1e3
        ax.semilogy(report.time, np.where(mm > 0, mm, np.nan), ".", markersize=2, color=color,
                    label=f"{label}: RMS {np.sqrt(np.mean(mm**2)):.4g} mm")  # fmt: skip
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel("position residual [mm]")
    ax.set_title("Residual per sample, before and after calibration")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False,
              markerscale=4)  # fmt: skip
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return buffer.getvalue()


def _mm(value: float, digits: str = ".4f") -> str:
    return "-" if not np.isfinite(value) else format(value * 1e3, digits)


def _table(header: list[str], rows: list[list[str]], classes: list[str] | None = None) -> str:
    head = "".join(
        f'<th class="name">{html.escape(h)}</th>' if k == 0 else f"<th>{html.escape(h)}</th>"
        for k, h in enumerate(header)
    )
    body = []
    for i, row in enumerate(rows):
        cells = "".join(
            f'<td class="name">{html.escape(c)}</td>' if k == 0 else f"<td>{html.escape(c)}</td>"
            for k, c in enumerate(row)
        )
        cls = f' class="{classes[i]}"' if classes and classes[i] else ""
        body.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _ranges(report: CalibrationReport) -> str:
    outside = {line.split(":")[0] for line in report.range_warnings}
    rows, classes = [], []
    for name, (lo, hi) in report.learned_ranges.items():
        used = report.held_out_ranges.get(name)
        rows.append([name, f"{lo:.3f}", f"{hi:.3f}", f"{hi - lo:.3f}",
                     "-" if used is None else f"{used[0]:.3f}",
                     "-" if used is None else f"{used[1]:.3f}",
                     "outside" if name in outside else ""])  # fmt: skip
        classes.append("outside" if name in outside else "")
    header = ["joint", "learned min", "learned max", "span", "held-out min", "held-out max", ""]
    return _table(header, rows, classes)


def _comparison(report: CalibrationReport) -> str:
    """The cross-validated comparison of models and of prior strengths (empty when none)."""
    if not (report.model_comparison or report.prior_comparison):
        return ""
    parts = ['<h2 id="model-comparison">Model comparison (cross-validated)</h2>']
    for title, values in (("model", report.model_comparison),
                          ("prior scale", report.prior_comparison)):  # fmt: skip
        if values:
            best = min(values, key=values.__getitem__)
            rows = [[k, _mm(v), "best" if k == best else ""] for k, v in values.items()]
            parts.append(_table([title, "held-out RMS [mm]", ""], rows))
    if report.prior_choice:
        parts.append(f"<p>{html.escape(report.prior_choice)}</p>")
    return "\n".join(parts)


def report_html(report: CalibrationReport) -> str:
    """The page (module docstring): HTML with its figure inlined, no external resource."""
    png = base64.b64encode(residual_figure_png(report)).decode("ascii")
    warnings = report.range_warnings
    if warnings:
        box = (
            '<div class="warning" id="range-warning"><b>Used outside the learned joint '
            "ranges.</b> The calibration determines only what the training motion excited; "
            "beyond these ranges the fit says nothing of its error (the held-out error below "
            "measures it on the held-out data only):<ul>"
            + "".join(f"<li>{html.escape(w)} [rad or m]</li>" for w in warnings)
            + "</ul></div>"
        )
    elif report.held_out_ranges:
        box = '<div class="ok">The held-out data stay within the learned joint ranges.</div>'
    else:
        box = '<div class="warning">No held-out data: the calibration is not validated.</div>'
    rms = lambda v: float(np.sqrt(np.mean(np.square(v)))) if len(v) else float("nan")  # noqa: E731
    residual_rows = [
        ["nominal", _mm(rms(report.residual_before)), _mm(float(np.max(report.residual_before,
                                                                        initial=0.0)))],
        ["calibrated", _mm(rms(report.residual_after)), _mm(float(np.max(report.residual_after,
                                                                         initial=0.0)))],
    ]  # fmt: skip
    has_std = any(np.isfinite(c.std) for c in report.combinations)
    has_error = any(np.isfinite(c.error) for c in report.combinations)
    angles = any(c.unit != "m" for c in report.combinations)
    units = [u for u in ("m", "rad", "rad/Nm") if any(c.unit == u for c in report.combinations)]
    big = " or ".join(units) or "m"
    small = " or ".join(f"m{u}" for u in units) or "mm"  # the changes, x 1000
    header = ["parameter or combination", f"nominal [{big}]", f"identified [{big}]"]
    header += ["unit"] * angles + [f"change [{small}]"]
    header += [f"std [{small}]"] * has_std + [f"error vs truth [{small}]"] * has_error
    header += ["status"] * (has_std or angles)
    rows = []
    for c in report.combinations:
        row = [c.name, f"{c.nominal:.6f}", f"{c.value:.6f}"] + [c.unit] * angles
        row += [_mm(c.value - c.nominal, "+.4f")]
        row += [_mm(c.std)] * has_std + [_mm(c.error, "+.2e")] * has_error
        rows.append(row + [c.status] * (has_std or angles))
    held = [[m, _mm(v[0]), _mm(v[1])] for m, v in report.held_out.items()]
    parts = [
        f"<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>{html.escape(report.title)}"
        f"</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(report.title)}</h1><p>{html.escape(report.task)}</p>",
        box,
        "<h2>Residuals per sample</h2>",
        f'<img id="residuals" alt="residuals before and after" src="data:image/png;base64,{png}">',
        _table(["model", "RMS [mm]", "max [mm]"], residual_rows),
        "<h2>Identified parameters</h2>",
        _table(header, rows),
        "<h2>Identifiability</h2><ul>"
        + "".join(f"<li>{html.escape(line)}</li>" for line in report.identifiability)
        + "</ul>",
        _comparison(report),
        "<h2>Held-out error</h2>",
        (f"<p>{html.escape(report.held_out_note)}</p>"
         + _table(["model", "RMS [mm]", "max [mm]"], held)) if held
        else "<p>No held-out data (give a validation log).</p>",
        "<h2>Joint ranges [rad or m]</h2>",
        _ranges(report),
    ]  # fmt: skip
    parts += [f"<p>{html.escape(n)}</p>" for n in report.notes]
    return "\n".join(parts) + "\n</body></html>\n"


def write_report(report: CalibrationReport, path: str | Path) -> Path:
    """Write :func:`report_html` to ``path`` (UTF-8, folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(report_html(report), encoding="utf-8")
    return path
