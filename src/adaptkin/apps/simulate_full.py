"""``adaptkin simulate --model offsets|full`` (``--base``, ``--marker``): the full geometric model.

:func:`simulate_full_model` builds the experiment
(:func:`adaptkin.arms.geometric_setup.geometric_arm_experiment`), runs and scores it
(:func:`adaptkin.arms.geometric_pipeline.run_geometry`), writes what
:class:`~adaptkin.arms.geometric_pipeline.GeometricSimulation` holds, ``report.html``, the figures
(:mod:`adaptkin.views.geometric_plots`) and the views of the translation model's path: ``--view``
(a live Meshcat server during the run, then its recording), ``--html`` and ``--still``
(:class:`~adaptkin.views.geometric_scene.GeometricScene`: the true arm at ``theta_true``, the
ghost at ``theta_hat(t)``, both at their base poses in the tracker frame), ``--error-scale``.
``--true-compliance`` (:func:`parse_true_compliance`) makes the true arm yield under gravity;
``--compliance`` estimates the compliances online.

:func:`check_full_model_options` refuses, naming the option, every ``simulate`` option this path
does not honour (:data:`TRANSLATION_ONLY`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from adaptkin.apps.cli_common import console, with_progress
from adaptkin.apps.cli_views import check_views, finish_live, start_views, write_scenes
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.robot import Robot

__all__ = [
    "TRANSLATION_ONLY",
    "check_full_model_options",
    "parse_true_compliance",
    "simulate_full_model",
]

#: ``simulate`` options of the translation model only, with the value each takes when not given
#: (``--information sum`` and ``--trajectory excitation`` are what the full model runs, and
#: pass).
TRANSLATION_ONLY = {
    "--true-urdf": None,
    "--information": "sum",
    "--trajectory": "excitation",
    "--q0": None,
    "--bounds": None,
    "--paper-stack": False,
    "--window": None,
    "--record-rate": None,
}

_WHY = {
    "--true-urdf": "the full model draws its true arm from --perturb and --perturb-angle",
    "--information": "the full model's estimator runs the information sum (sum)",
    "--trajectory": "the full model tracks its joint excitation (excitation)",
}


def check_full_model_options(values: dict[str, Any]) -> None:
    """Refuse the options ``simulate --model offsets|full`` does not honour.

    Args:
        values: Option name (``"--q0"``) -> the value given; the names of
            :data:`TRANSLATION_ONLY`.

    Raises:
        InvalidArgument: Naming the first option that differs from what the full model runs.
    """
    for option, unset in TRANSLATION_ONLY.items():
        if values.get(option, unset) != unset:
            why = _WHY.get(option, "applies to the translation model (--model translations) only")
            raise InvalidArgument(option, why)


def parse_true_compliance(text: str | None, nominal: Robot, frame: str) -> dict[str, float]:
    """``--true-compliance``: ``C`` (every revolute joint of the chain to ``frame`` whose links
    below carry mass) or ``JOINT=C,...`` [rad/Nm], in the convention of ``<joint>.compliance``
    (negative: the joint yields to its load); ``{}`` for None.

    Raises:
        InvalidArgument: Not a number or ``JOINT=C`` pairs (the joints themselves are checked
            by the model: revolute chain joints that carry mass).
    """
    if text is None:
        return {}
    import numpy as np

    from adaptkin.model.compliance import carried_mass
    from adaptkin.model.geometry_parameters import chain_joints

    def value(item: str) -> float:
        try:
            number = float(item)
        except ValueError:
            number = float("nan")
        if not np.isfinite(number):
            raise InvalidArgument(
                "--true-compliance", f"{item!r} is not a finite number [rad/Nm]; expected C "
                "(every revolute chain joint) or JOINT=C,... (e.g. arm_2_joint=-5e-4)"
            )  # fmt: skip
        return number

    if "=" not in text:
        masses = carried_mass(nominal.model)
        c = value(text.strip())
        return {j.name: c for j in chain_joints(nominal, frame)
                if j.moving and j.kind == "revolute" and masses[j.joint_id] > 0.0}  # fmt: skip
    out = {}
    for item in text.split(","):
        joint, _, number = item.partition("=")
        if not joint.strip() or not _:
            raise InvalidArgument(
                "--true-compliance", f"{item!r}: expected JOINT=C [rad/Nm] pairs, or one C"
            )
        out[joint.strip()] = value(number.strip())
    return out


def simulate_full_model(
    nominal: Robot,
    frame: str | None,
    axes: str,
    joints: str | None,
    params: str | None,
    model: str,
    base: bool,
    marker: bool,
    perturb: float,
    perturb_angle: float,
    duration: float,
    rate: float,
    noise: float,
    seed: int,
    out: Path,
    excitation: str = "default",
    plots: bool = True,
    svg: bool = False,
    view: bool = False,
    html: Path | None = None,
    still: float | None = None,
    error_scale: float = 1.0,
    online_parameters: str = "identifiable",
    registration_postures: int = 12,
    true_compliance: dict[str, float] | None = None,
    compliance: bool = False,
) -> None:
    """``simulate --model offsets|full`` (module docstring); the view options as
    :func:`adaptkin.apps.cli_views.run_and_write`'s; ``true_compliance`` and ``compliance`` as
    :func:`adaptkin.arms.geometric_setup.geometric_arm_experiment`'s."""
    from adaptkin.arms.geometric_pipeline import run_geometry
    from adaptkin.arms.geometric_setup import geometric_arm_experiment

    check_views(duration, out, view, html, still, error_scale)
    console.print(f"full geometric model ({model}{', base' if base else ''}"
                  f"{', marker' if marker else ''}): re-linearised online estimation")  # fmt: skip
    experiment = geometric_arm_experiment(
        nominal, frame, axes, joints, model, base, marker,
        None if params is None else params.split(","), perturb, perturb_angle, seed, duration,
        rate, noise, excitation=excitation, online_parameters=online_parameters,
        registration_postures=registration_postures, true_compliance=true_compliance,
        compliance=compliance,
    )  # fmt: skip
    live = start_views(experiment, out, view, None, None, error_scale) if view else None
    simulation = with_progress(
        lambda progress: run_geometry(experiment, callback=_with_progress(live, progress, duration))
    )
    written = simulation.write(out)
    for line in simulation.lines():
        console.print(line)
    from adaptkin.arms.geometric_simulation_report import geometric_simulation_report
    from adaptkin.views.report_html import write_report

    report = geometric_simulation_report(simulation)
    write_report(report, out / "report.html")
    written.append("report.html")
    for line in report.range_warnings:
        console.print(f"held-out configurations outside the run's joint ranges: {line}")
    written += write_full_views(simulation, out, live, plots, svg, html, still, error_scale)
    from adaptkin.apps.predicted_lines import geometric_simulation_prediction

    console.print(geometric_simulation_prediction(simulation, noise, out))
    console.print(f"wrote {out}/" + ", ".join(written))


def _with_progress(live: Any, progress: Any, duration: float) -> Any:
    """The run's callback: the progress bar (fraction of ``duration`` [s]) and the live view."""

    marks = iter([k / 100 for k in range(1, 101)])
    state = {"next": next(marks)}

    def callback(t: float, q: Any, theta: Any) -> None:
        if t >= state["next"] * duration:  # every 1 % of the run
            progress(min(1.0, t / duration))
            state["next"] = next(marks, 2.0)
        if live is not None:
            live(t, q, theta)

    return callback


def write_full_views(
    simulation: Any,
    out: Path,
    live: Any,
    plots: bool,
    svg: bool,
    html: Path | None,
    still: float | None,
    error_scale: float,
) -> list[str]:
    """The figures, ``--html``, ``--still`` and the live view's recording of a finished
    :class:`~adaptkin.arms.geometric_pipeline.GeometricSimulation`; returns the figure files'
    names (in ``out``)."""
    from adaptkin.views.geometric_run import geometric_run_result

    experiment = simulation.experiment
    result = geometric_run_result(experiment, simulation.run)
    names: list[str] = []
    if plots:
        from adaptkin.views.geometric_plots import plot_geometric_run

        formats = ("png", "svg") if svg else ("png",)
        files = plot_geometric_run(result, experiment.geometry, out, formats, simulation.held_out_q)
        names = [f.name for f in files]

    def scene() -> Any:
        from adaptkin.views.geometric_scene import GeometricScene

        return GeometricScene.from_experiment(experiment, error_scale=error_scale)

    write_scenes(result, scene, out, html, still)
    finish_live(live, result)
    return names
