"""The calibration report of a simulated full-model identification (``adaptkin simulate
--model offsets|full``'s ``report.html``).

:func:`geometric_simulation_report` fills :class:`adaptkin.calibration.report_data.
CalibrationReport` from a :class:`adaptkin.arms.geometric_pipeline.GeometricSimulation`:

- residuals: ``|x(t) - x(q(t); theta)|`` [m] of the measured (noisy) point at up to 2000 samples
  of the run, for the nominal model and the final online estimate;
- identifiability: pivoted QR of the run's stacked Jacobian at the final estimate (up to
  ``samples`` evenly spaced samples, the measured branch's own parameters first on a tree,
  :func:`adaptkin.calibration.geometric_directions.identifiable_columns`): the identified
  parameters, the dependent ones named with the combination they move with, the condition
  number; the parameters held at nominal on a tree; other branches moved;
- combinations (:func:`adaptkin.calibration.geometric_report.geometric_combinations`): the
  final estimate, no standard deviation (online), the error against the truth for identified
  parameters that no dependent one moves with;
- held-out error: the nominal, online (and batch) estimates against the true arm on the
  pipeline's held-out configurations, and their joint ranges against the run's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from adaptkin.calibration.geometric_directions import (
    identifiable_columns,
    pivot_order,
)
from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_hints import stacked_jacobian
from adaptkin.calibration.geometric_report import (
    combination_text,
    geometric_combinations,
    position_residuals,
)
from adaptkin.calibration.joint_ranges import joint_ranges
from adaptkin.calibration.report_data import CalibrationReport

if TYPE_CHECKING:
    from adaptkin.arms.geometric_pipeline import GeometricSimulation

__all__ = ["geometric_simulation_report"]


def geometric_simulation_report(
    simulation: GeometricSimulation, samples: int = 2000, jacobian_samples: int = 300
) -> CalibrationReport:
    """The report of a simulated full-model identification (module docstring).

    Args:
        simulation: From :func:`adaptkin.arms.geometric_pipeline.simulate_geometry`.
        samples: Largest number of residual samples.
        jacobian_samples: Largest number of samples in the identifiability's Jacobian.
    """
    experiment, run = simulation.experiment, simulation.run
    geometry, task = experiment.geometry, experiment.task
    theta, zero = run.theta_final, np.zeros(geometry.size)
    idx = np.unique(np.linspace(0, len(run.t) - 1, min(samples, len(run.t))).astype(int))
    rows = np.unique(np.linspace(0, len(run.t) - 1, min(jacobian_samples, len(run.t))).astype(int))
    orientation = experiment.orientation_weight if task.has_orientation else None
    J = stacked_jacobian(geometry, theta, run.q[rows], orientation)
    # the batch fit's pivot order on the run's configurations: a task's locked joints are still
    identified, dependent, combinations, condition = identifiable_columns(
        J, 1e-6, *pivot_order(geometry, run.q[rows])
    )
    names = geometry.names
    lines = simulation.lines() + [
        f"{len(identified)} of {geometry.size} parameters identified by the motion of the run at "
        f"the final estimate (condition {condition:.3g}); {len(dependent)} dependent"
    ]
    held = simulation.summary["held"]
    if held:
        lines.append(f"held at nominal (shared with other branches, dependent): {', '.join(held)}")
    lines += [f"{names[k]}: moves with {combination_text(names, combinations.get(k, {}))}"
              for k in dependent]  # fmt: skip
    held_out: dict[str, tuple[float, float]] = {}
    held_ranges: dict[str, tuple[float, float]] = {}
    Q = simulation.held_out_q
    active = list(task.joints)
    if Q is not None:
        x_true, _, _ = predict(experiment.true_geometry, experiment.theta_true, Q)
        for label, value in (("nominal", zero), ("online", theta)):
            error = position_residuals(geometry, value, Q, x_true)
            held_out[label] = (float(np.sqrt(np.mean(error**2))), float(error.max()))
        held_ranges = joint_ranges(active, np.array([task.active(q) for q in Q]))
    return CalibrationReport(
        title=f"adaptkin simulate --model: {geometry.robot.name}",
        task=f"frame {task.frame}, axes {','.join(task.axes)}, joints {', '.join(active)}; "
        f"{geometry.size} parameters of the full geometric model",
        time=run.t[idx],
        residual_before=position_residuals(geometry, zero, run.q[idx], run.x[idx]),
        residual_after=position_residuals(geometry, theta, run.q[idx], run.x[idx]),
        combinations=geometric_combinations(
            geometry, theta, identified, combinations, truth=experiment.theta_true
        ),
        identifiability=lines,
        held_out=held_out,
        held_out_note=f"{len(Q) if Q is not None else 0} seeded random configurations of the "
        "active joints within their limits, against the true arm (the batch fit on the same "
        "run: summary.json)",
        learned_ranges=joint_ranges(active, np.array([task.active(q) for q in run.q[idx]])),
        held_out_ranges=held_ranges,
        notes=["Simulated: parameters are changes from the nominal URDF (nominal 0), "
               "translations [m], rotations and revolute joint offsets [rad]; the online "
               "estimate has no standard deviation (`adaptkin identify --model` gives them)."],
    )  # fmt: skip
