"""The calibration report of a simulated identification (``adaptkin simulate``'s
``report.html``).

:func:`simulation_report` fills :class:`adaptkin.calibration.report_data.CalibrationReport` from an
:class:`adaptkin.arms.pipeline.ArmSimulation`:

- residuals: ``|x(t) - x_model(q(t))|`` on the task's position axes [m] at up to 2000 samples of
  the run, ``x`` the measured (noisy) position, for the nominal model and the calibrated one
  (the final estimate on the base parameters);
- combinations: each base parameter's combination text, nominal, final estimate and its error
  against the true combination (the online estimate has no standard deviation);
- held-out error: :attr:`ArmSimulation.validation` (200 seeded random configurations of the
  active joints within their limits), and those configurations' joint ranges against the ranges
  the run moved over (chain joints not active stay at their locked value in both).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from adaptkin.calibration.identifiability import random_configurations
from adaptkin.calibration.joint_ranges import joint_ranges
from adaptkin.calibration.report_data import CalibrationReport, Combination
from adaptkin.calibration.validation import HELD_OUT_SEED

if TYPE_CHECKING:
    from adaptkin.arms.pipeline import ArmSimulation

__all__ = ["simulation_report"]


def simulation_report(simulation: ArmSimulation, samples: int = 2000) -> CalibrationReport:
    """The report of a simulated identification (module docstring).

    Args:
        simulation: From :func:`adaptkin.arms.pipeline.simulate_arm` or ``run_simulation``.
        samples: Largest number of residual samples.
    """
    setup, result, validation = simulation.setup, simulation.result, simulation.validation
    task, nominal = setup.task, setup.nominal
    beta = result.phi_final
    calibrated = setup.calibrated_robot(beta)
    idx = np.unique(np.linspace(0, len(result.t) - 1, min(samples, len(result.t))).astype(int))
    columns = result.position_columns
    rows = [task.rows[k] for k in columns]
    before, after = [], []
    for k in idx:
        x = result.x[k, columns]
        before.append(np.linalg.norm(x - nominal.frame_position(result.q[k], task.frame)[rows]))
        after.append(np.linalg.norm(x - calibrated.frame_position(result.q[k], task.frame)[rows]))
    texts = setup.report.combination_texts()
    truth = setup.beta_true
    combinations = [
        Combination(texts[k], float(setup.parameters.nominal[k]), float(beta[k]),
                    error=float(beta[k] - truth[k]))
        for k in range(len(beta))
    ]  # fmt: skip
    chain = list(task.joints)
    held_out_q = random_configurations(nominal, task, validation.samples,
                                       setup.experiment.seed + HELD_OUT_SEED)  # fmt: skip
    held_out = np.array([task.active(q) for q in held_out_q])
    run = np.array([task.active(q) for q in result.q[idx]])
    return CalibrationReport(
        title=f"adaptkin simulate: {nominal.name}",
        task=f"frame {task.frame}, axes {','.join(task.axes)}, joints {', '.join(task.joints)}",
        time=result.t[idx],
        residual_before=np.array(before),
        residual_after=np.array(after),
        combinations=combinations,
        identifiability=setup.report.lines()
        + ([setup.task_note] if setup.task_note else []),
        held_out={
            "nominal": (validation.rms_nominal_mm / 1e3, validation.max_nominal_mm / 1e3),
            "calibrated": (validation.rms_calibrated_mm / 1e3, validation.max_calibrated_mm / 1e3),
        },
        held_out_note=f"{validation.samples} seeded random configurations of the active joints "
        "within their limits, against the true arm",
        learned_ranges=joint_ranges(chain, run),
        held_out_ranges=joint_ranges(chain, held_out),
        notes=["Simulated: the truth is known, so each combination's error is shown; the "
               "online estimate has no standard deviation (`adaptkin identify` gives them)."],
    )  # fmt: skip
