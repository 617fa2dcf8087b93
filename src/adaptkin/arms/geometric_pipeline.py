r"""The full-model simulate pipeline: run, validate, export (what ``adaptkin simulate --model``
writes), as a library function.

:func:`simulate_geometry` builds the experiment (:func:`adaptkin.arms.geometric_setup.
geometric_arm_experiment`), runs it (:func:`run_geometry`, which takes a built experiment and a
step callback, e.g. a live view), scores the nominal and the online estimate against the true
arm on held-out configurations (:mod:`adaptkin.calibration.geometric_validation`: seeded uniform
draws of the task's joints within ``[-pi, pi]`` and their limits) and returns a
:class:`GeometricSimulation`, whose :meth:`~GeometricSimulation.write` writes ``run.npz``,
``summary.json``, ``calibrated.urdf`` (origins ``xyz`` and ``rpy``, joint offsets folded in),
``frames.json`` (base pose and marker) and ``true.urdf``. Its ``run.npz`` holds the robot's
one-dof ``joints`` and the measured ``axes`` too, so that ``read_log(path, robot=...)`` reads it
as a tracker log (``adaptkin identify --log run.npz``). A true arm with gravity compliances
(``true_compliance``, :class:`~adaptkin.sim.geometric_experiment.GeometricExperiment`) is scored
as it deflects; ``summary.json`` names them (``true_compliance_rad_per_Nm``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from adaptkin.arms.geometric_setup import geometric_arm_experiment
from adaptkin.calibration.frames_file import write_frames
from adaptkin.calibration.geometric_fit import fit_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.calibration.joint_ranges import limit_excursions, limit_warnings
from adaptkin.calibration.urdf_export import write_calibrated_urdf
from adaptkin.control.geometric_controller import GeometricController
from adaptkin.model.branches import BranchMotion, off_branch_motion
from adaptkin.model.robot import Robot
from adaptkin.sim.geometric_experiment import GeometricExperiment, GeometricRun

__all__ = ["GeometricSimulation", "run_geometry", "simulate_geometry"]

#: Held-out configurations of the validation, and their seed offset.
HELD_OUT, HELD_OUT_SEED = 200, 10_007


@dataclass
class GeometricSimulation:
    """Everything ``simulate --model`` writes.

    Attributes:
        experiment: The experiment that ran.
        run: Its record.
        held_out: ``{"nominal": rms, "online": rms}`` [m] against the true arm, with
            ``"start"`` (the initial estimate, a tracker registration) and ``"batch"`` when there.
        off_branch: End links off the measured branch that the online estimate moves
            (:func:`adaptkin.model.branches.off_branch_motion`; ``summary.json: off_branch``):
            empty unless a parameter shared with other branches of a tree was estimated.
        held_out_q: The held-out configurations (HELD_OUT, nq) of ``held_out``.
    """

    experiment: GeometricExperiment
    run: GeometricRun
    held_out: dict[str, float]
    off_branch: list[BranchMotion] = field(default_factory=list)
    held_out_q: np.ndarray | None = None

    @property
    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (position [m] and orientation [rad] errors apart)."""
        e, rows = self.run.e, list(self.experiment.task.rows)
        position = [k for k, r in enumerate(rows) if r < 3]
        orientation = [k for k, r in enumerate(rows) if r >= 3]
        tail = max(1, len(e) // 20)
        return {
            "model": self.experiment.geometry.names,
            "parameters": len(self.experiment.geometry.names),
            "held_out_rms_m": self.held_out,
            "held_out_configurations": HELD_OUT,
            "relinearizations": self.run.relinearizations,
            "tracking_error_position_final_m": float(np.max(np.abs(e[-tail:, position])))
            if position
            else None,
            "tracking_error_orientation_final_rad": float(np.max(np.abs(e[-tail:, orientation])))
            if orientation
            else None,
            "tracking_error_position_max_after_2s_m": self.tracking_after(2.0),
            "duration_s": self.experiment.duration,
            "rate_hz": self.experiment.rate,
            "noise_std_m": self.experiment.noise_std,
            "held": [n for n in self.experiment.geometry.names
                     if n not in set(self.experiment.estimated_geometry.names)],
            "off_branch": [m.to_dict() for m in self.off_branch],
            "joint_limits_exceeded": self.limit_excursions(),
            "sigma_min_jhat": self.conditioning(),
            "true_compliance_rad_per_Nm": dict(self.experiment.true_compliance or {}),
        }  # fmt: skip

    def conditioning(self) -> dict[str, Any]:
        """The run's closest approach to a singularity of the estimated task Jacobian: the
        smallest ``sigma_min(Jhat)`` the controller computed and when, and the steps it damped
        (below ``singular_threshold``). The controller computes ``sigma_min`` only on steps
        its cheap bound does not certify above the threshold (NaN on the others)."""
        sigma, t = self.run.sigma_min, self.run.t
        threshold = self.experiment.settings.singular_threshold
        computed = np.isfinite(sigma)
        if not computed.any():
            return {"threshold": threshold, "min": None, "t_min_s": None, "damped_steps": 0}
        k = int(np.nanargmin(sigma))
        return {"threshold": threshold, "min": float(sigma[k]), "t_min_s": float(t[k]),
                "damped_steps": int(np.sum(sigma[computed] < threshold))}  # fmt: skip

    def conditioning_line(self) -> str:
        """:meth:`conditioning` for the console."""
        c = self.conditioning()
        if c["min"] is None or c["damped_steps"] == 0:
            return f"sigma_min(Jhat) stayed above the damping threshold {c['threshold']:g}"
        return (f"sigma_min(Jhat) fell below the damping threshold {c['threshold']:g} on "
                f"{c['damped_steps']} steps (min {c['min']:.3g} at {c['t_min_s']:.2f} s): the "
                "run passed near a singularity")  # fmt: skip

    def limit_excursions(self) -> dict[str, dict[str, list[float]]]:
        """Joints the run moved outside their URDF limits
        (:func:`adaptkin.calibration.joint_ranges.limit_excursions`)."""
        return limit_excursions(self.experiment.geometry.robot, self.run.q)

    def tracking_after(self, after: float) -> float | None:
        """The largest norm [m] of the position tracking error from ``after`` [s] on (None for
        a run no longer than that or without position rows)."""
        rows, e, t = list(self.experiment.task.rows), self.run.e, self.run.t
        position = [k for k, r in enumerate(rows) if r < 3]
        if not position or t[-1] <= after:
            return None
        return float(np.linalg.norm(e[t >= after][:, position], axis=1).max())

    def lines(self) -> list[str]:
        """The console summary."""
        h = self.held_out
        tracking = self.tracking_after(2.0)
        return (
            [
                f"{len(self.experiment.geometry.names)} parameters, "
                f"{self.run.relinearizations} re-linearisations",
                f"held-out RMS vs the true arm ({HELD_OUT} configurations): nominal "
                f"{h['nominal'] * 1e3:.4f} mm, "
                + (
                    f"start (the tracker registration) {h['start'] * 1e3:.3g} mm, "
                    if "start" in h
                    else ""
                )
                + f"online {h['online'] * 1e3:.3g} mm"
                + (f", batch on the same run {h['batch'] * 1e3:.3g} mm" if "batch" in h else ""),
            ]
            + (
                []
                if tracking is None
                else [f"largest position tracking error after 2 s: {tracking * 1e3:.3g} mm"]
            )
            + [self.conditioning_line()]
            + self.compliance_lines()
            + [f"other branch moved: {m.line()}" for m in self.off_branch]
            + self.limit_warnings()
        )

    def compliance_lines(self) -> list[str]:
        """The true arm's gravity compliances: those the online model estimated, and the
        command that fits the others from the run's log."""
        experiment = self.experiment
        if not experiment.true_compliance:
            return []
        geometry, task = experiment.geometry, experiment.task
        online = set(experiment.estimated_geometry.names)
        values = ", ".join(f"{joint} {c * 1e3:.3g}" for joint, c in
                           experiment.true_compliance.items())  # fmt: skip
        lines = [f"the true arm yields under gravity ({values} mrad/Nm)"]
        final, names = self.run.theta_final, geometry.names
        estimated = [f"{joint} {final[names.index(f'{joint}.compliance')] * 1e3:.4g}"
                     for joint in experiment.true_compliance
                     if f"{joint}.compliance" in online]  # fmt: skip
        if estimated:
            lines.append(f"online estimate of the compliances (mrad/Nm): {', '.join(estimated)}")
        if len(estimated) < len(experiment.true_compliance):
            kinds = {p.kind for p in geometry.parameters}
            flags = " --base" * ("base" in kinds) + " --marker" * ("marker" in kinds)
            model = "full" if "rotation" in kinds else "offsets"
            axes = "x,y,z,rx,ry,rz" if task.has_orientation else "x,y,z"  # what run.npz has
            lines.append(
                "the online model does not estimate all of them; to fit them from this run: "
                f"adaptkin identify --urdf {geometry.robot.urdf_path} --frame {geometry.frame} "
                f"--axes {axes} --log OUT/run.npz --model {model}{flags} --compliance"
            )
        return lines

    def limit_warnings(self) -> list[str]:
        """One line per joint the run moved outside its URDF limits, and why that happens
        with the base estimated."""
        lines = limit_warnings(self.limit_excursions())
        based = any(p.kind == "base" for p in self.experiment.geometry.parameters)
        if lines and based and self.experiment.theta_initial is None:
            lines.append(
                "  the true base is drawn 10 x --perturb (and --perturb-angle) from the nominal, "
                "and the desired path, planned on the nominal, moves with it: on a small arm "
                "try a smaller --perturb"
            )
        return lines

    def write(self, out: str | Path) -> list[str]:
        """Write the files (module docstring) into ``out``; returns their names."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        geometry, run = self.experiment.geometry, self.run
        task = self.experiment.task
        axes = ["x", "y", "z"] + (["rx", "ry", "rz"] if task.has_orientation else [])
        np.savez_compressed(
            out / "run.npz", t=run.t, q=run.q, x=run.x, R=run.R, e=run.e, tau=run.tau,
            theta=run.theta, theta_true=run.theta_true, names=np.array(run.names, dtype=str),
            joints=np.array(geometry.robot.one_dof_joint_names, dtype=str),
            axes=np.array(axes, dtype=str),
        )  # fmt: skip
        (out / "summary.json").write_text(json.dumps(self.summary, indent=2))
        source = geometry.robot.urdf_path
        assert source is not None
        for name, theta in (("calibrated.urdf", run.theta_final), ("true.urdf", run.theta_true)):
            origins = {j: o.homogeneous for j, o in geometry.origins(theta).items()}
            write_calibrated_urdf(source, out / name, origins)
        theta = run.theta_final
        base = geometry.base_pose(theta)
        compliance = geometry.compliance_values(theta)  # estimated online, when selected
        write_frames(
            out / "frames.json", base.translation, pin.rpy.matrixToRpy(base.rotation),
            geometry.frame, geometry.marker_position(theta), compliance, source,
        )  # fmt: skip
        return ["run.npz", "summary.json", "calibrated.urdf", "true.urdf", "frames.json"]


def simulate_geometry(
    nominal: Robot,
    frame: str | None = None,
    axes: str | Sequence[str] = "x,y,z,rx,ry,rz",
    joints: str | Sequence[str] | None = None,
    model: str = "full",
    base: bool = False,
    marker: bool = False,
    params: Sequence[str] | None = None,
    perturb: float = 0.005,
    perturb_angle: float = 0.005,
    duration: float = 10.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    seed: int = 0,
    batch: bool = True,
    excitation: str = "default",
    online_parameters: str = "identifiable",
    registration_postures: int = 12,
    true_compliance: dict[str, float] | None = None,
    compliance: bool = False,
) -> GeometricSimulation:
    """Run the pipeline (module docstring); arguments as
    :func:`adaptkin.arms.geometric_setup.geometric_arm_experiment`. With ``batch``, also the
    batch fit (:func:`adaptkin.calibration.geometric_fit.fit_geometry`) on the run's own
    samples, scored the same way (``held_out["batch"]``); ``excitation`` ``default``,
    ``designed`` or ``active``."""
    experiment = geometric_arm_experiment(
        nominal, frame, axes, joints, model, base, marker, params, perturb, perturb_angle, seed,
        duration, rate, noise_std, excitation=excitation, online_parameters=online_parameters,
        registration_postures=registration_postures, true_compliance=true_compliance,
        compliance=compliance,
    )  # fmt: skip
    return run_geometry(experiment, batch)


def run_geometry(
    experiment: GeometricExperiment,
    batch: bool = True,
    callback: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
    controller: GeometricController | None = None,
) -> GeometricSimulation:
    """Run a built experiment and score it (the second half of :func:`simulate_geometry`;
    ``callback`` and ``controller`` as :meth:`GeometricExperiment.run`'s, e.g. a live view, a
    controller the caller reads during the run)."""
    run = experiment.run(controller=controller, callback=callback)
    seed, nominal = experiment.seed, experiment.geometry.robot
    rng = np.random.default_rng(seed + HELD_OUT_SEED)
    task = experiment.task
    model_ = nominal.model
    lower, upper = [], []
    for v in task.v_indices:
        j = next(k for k, jm in enumerate(model_.joints) if jm.idx_v == v)
        i = model_.joints[j].idx_q
        lower.append(max(model_.lowerPositionLimit[i], -np.pi))
        upper.append(min(model_.upperPositionLimit[i], np.pi))
    Q = np.array([task.configuration(rng.uniform(lower, upper)) for _ in range(HELD_OUT)])
    geometry, truth = experiment.geometry, experiment.true_geometry

    def against_truth(theta: np.ndarray) -> float:
        return held_out_rms(geometry, theta, experiment.theta_true, Q, truth)

    held_out = {"nominal": against_truth(np.zeros(geometry.size)),
                "online": against_truth(run.theta_final)}  # fmt: skip
    if experiment.theta_initial is not None:  # where the run started (a tracker registration)
        held_out["start"] = against_truth(experiment.planned_theta)
    if batch:
        R = run.R if experiment.task.has_orientation else None
        held_out["batch"] = against_truth(fit_geometry(geometry, run.q, run.x, R).theta)
    off_branch = off_branch_motion(
        nominal, experiment.geometry.robot_at(run.theta_final), experiment.task.frame, seed=seed
    )
    return GeometricSimulation(experiment, run, held_out, off_branch, Q)
