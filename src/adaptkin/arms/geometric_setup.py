r"""Simulated full-model calibration of any arm: the true arm, the task, the excitation.

:func:`geometric_arm_experiment` perturbs the nominal model (every selected origin translation
by ``N(0, perturb)`` [m], origin rotation by ``N(0, perturb_angle)`` [rad] per axis, joint
offset by ``N(0, 2 perturb_angle)`` [rad], the base by ``N(0, 10 perturb)`` [m] and
``N(0, 10 perturb_angle)`` [rad], the marker by ``N(0, 4 perturb)`` [m]; seeded), chooses a
well-conditioned start and a reachable, designed or active excitation as the translation-only
arms do (:mod:`adaptkin.arms.setup`; the designed one for the full model's information at the
nominal model, the active one choosing its deviations from the controller's re-linearised
information at its current estimate), and returns a
:class:`adaptkin.sim.geometric_experiment.GeometricExperiment`.

With the base pose estimated (all six ``base.*``), the run starts as a calibration of a real arm
does: the tracker frame (and the marker, when estimated) is first registered on
``registration_postures`` static postures of the task's joints measured on the true arm with
the run's noise, at the nominal joints (:func:`initial_registration`, the batch fit's first
step); the controller starts from that estimate and the desired path is planned through it, so
the arm moves as the nominal excitation says instead of following a path displaced by the
unknown base (which drove small arms past their joint limits).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from adaptkin.arms.active_information import GeometricSource
from adaptkin.arms.excitation_geometric import GeometricInformation
from adaptkin.arms.excitations import build_excitation
from adaptkin.arms.setup import ARM_SETTINGS, default_frame, default_joints
from adaptkin.calibration.geometric_fit import FitSettings, fit_geometry
from adaptkin.calibration.geometric_identifiability import held_dependent, held_shared
from adaptkin.calibration.identifiability import analyse, random_configurations
from adaptkin.calibration.posture_prior import prior_std
from adaptkin.control.geometric_controller import RelinearizationSettings
from adaptkin.control.settings import ControllerSettings
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.starts import choose_start
from adaptkin.model.task import Task, parse_axes, parse_names
from adaptkin.sim.geometric_experiment import GeometricExperiment

__all__ = [
    "ONLINE_PARAMETERS",
    "REGISTRATION_SEED",
    "geometric_arm_experiment",
    "initial_registration",
    "perturbation",
]

#: Offset of the registration postures' seed (and their noise's) from the run's seed.
REGISTRATION_SEED = 5000

#: Which parameters the online controller estimates (:func:`geometric_arm_experiment`).
ONLINE_PARAMETERS = ("all", "identifiable")


def perturbation(
    geometry: GeometricModel, perturb: float, perturb_angle: float, seed: int
) -> np.ndarray:
    """A seeded true ``theta`` (module docstring): the standard deviations of
    :func:`adaptkin.calibration.posture_prior.prior_std` (the posture design's prior); zero on
    gravity compliances (their true values are given: ``true_compliance``)."""
    rng = np.random.default_rng(seed)
    std = prior_std(geometry, perturb, perturb_angle)  # 0 on compliances: given, not drawn
    theta = np.zeros(geometry.size)
    for k in range(geometry.size):
        theta[k] = rng.normal(0.0, std[k])
    return theta


def initial_registration(
    geometry: GeometricModel,
    theta_true: np.ndarray,
    task: Task,
    postures: int,
    noise_std: float,
    seed: int,
    estimated: Sequence[str] | None = None,
    truth: GeometricModel | None = None,
) -> np.ndarray | None:
    """A start estimate from a registration of the tracker frame (module docstring).

    The base and marker parameters alone are fitted
    (:func:`adaptkin.calibration.geometric_fit.fit_geometry`: rigid registration, then
    Gauss-Newton; every joint parameter nominal) on ``postures`` seeded static postures of
    ``task``'s joints within their limits, measured on the true arm ``theta_true`` with
    ``noise_std`` [m] per axis (and ``noise_std / 0.1`` [rad] on a pose task). When the
    controller estimates only ``estimated``, that registration is then expressed in those
    parameters, the others at nominal: their least-squares fit to the registered model's
    predictions on 200 configurations of the task (a held base parameter's direction is carried
    by the identified one it moves with). ``truth``: the true arm's model when it is not
    ``geometry`` (a compliant one, :attr:`adaptkin.sim.geometric_experiment.GeometricExperiment.
    true_geometry`).

    Returns:
        The start (p,), zero on every parameter not estimated; ``None`` when the model does not
        estimate all six base parameters or ``postures`` is 0.
    """
    if postures <= 0 or sum(par.kind == "base" for par in geometry.parameters) < 6:
        return None
    frame = [n for n, par in zip(geometry.names, geometry.parameters, strict=True)
             if par.kind in ("base", "marker")]  # fmt: skip
    orientation = task.has_orientation
    q = random_configurations(geometry.robot, task, postures, seed + REGISTRATION_SEED)
    rng = np.random.default_rng(seed + REGISTRATION_SEED)
    x, R = (truth or geometry).linearize(theta_true).evaluate_many(q)[:2]
    x = x + rng.normal(0.0, noise_std, x.shape)
    if orientation and noise_std > 0:
        R = np.array([pin.exp3(rng.normal(0.0, noise_std / 0.1, 3)) @ Rk for Rk in R])
    plain = FitSettings(outlier_threshold=None)
    registration = GeometricModel(geometry.robot, geometry.frame, frame)
    fit = fit_geometry(registration, q, x, R if orientation else None, plain, statistics=False)
    theta = _scattered(geometry, frame, fit.theta)
    if estimated is None or set(frame) <= set(estimated):
        return theta
    # the registered model in the controller's parameters: fit to its predictions
    Q = random_configurations(geometry.robot, task, 200, seed + REGISTRATION_SEED + 1)
    xs, Rs = geometry.linearize(theta).evaluate_many(Q)[:2]
    own = GeometricModel(geometry.robot, geometry.frame, list(estimated))
    projected = fit_geometry(own, Q, xs, Rs if orientation else None, plain, statistics=False)
    return _scattered(geometry, own.names, projected.theta)


def _scattered(geometry: GeometricModel, names: Sequence[str], values: np.ndarray) -> np.ndarray:
    """``geometry``'s vector (p,) with ``values`` at ``names``, zero elsewhere."""
    out = np.zeros(geometry.size)
    out[[geometry.names.index(name) for name in names]] = values
    return out


def geometric_arm_experiment(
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
    seed: int = 0,
    duration: float = 10.0,
    rate: float = 1000.0,
    noise_std: float = 0.0,
    settings: ControllerSettings = ARM_SETTINGS,
    relinearization: RelinearizationSettings | None = None,
    excitation: str = "default",
    online_parameters: str = "identifiable",
    registration_postures: int = 12,
    true_compliance: dict[str, float] | None = None,
    compliance: bool = False,
) -> GeometricExperiment:
    """Build a full-model online calibration experiment on any arm.

    Args:
        nominal: Nominal robot (loaded from a URDF file).
        frame: Task frame; default the catalogue's.
        axes: Task axes in the measurement frame.
        joints: Active joints, as many as axes, or more (a redundant task: the damped
            pseudo-inverse law, the null space following the excitation's joints); default
            the chain's.
        model: Preset ``translations``, ``offsets`` or ``full``.
        base, marker: Also identify the base pose and the marker.
        params: Explicit parameter names or globs instead of the preset.
        perturb, perturb_angle: Size of the true arm's perturbation [m], [rad].
        seed: Seed of the perturbation, start and excitation.
        duration, rate, noise_std: Length [s], control rate [Hz], position noise [m].
        settings: Controller gains (the estimator is the information sum).
        relinearization: When to re-linearise.
        excitation: ``default``, ``designed`` or ``active``
            (:func:`adaptkin.arms.excitations.build_excitation`, designed for the full model's
            own information, linearised at the nominal URDF, on its identified columns:
            :class:`adaptkin.arms.excitation_geometric.GeometricInformation`; the active one
            is that design with deviations chosen from the controller's information at its
            estimate: :class:`adaptkin.arms.active_information.GeometricSource` on the
            estimated parameters).

        online_parameters: ``identifiable`` (default): the controller estimates only the
            columns the task identifies on a generic arm near the nominal
            (:func:`~adaptkin.calibration.geometric_identifiability.held_dependent`), as the
            batch fit holds the others; ``all``: every selected parameter but, on a tree,
            those shared with other branches that the task leaves dependent
            (:func:`adaptkin.calibration.geometric_identifiability.held_shared`), so the
            structurally unidentifiable directions of a serial chain are estimated too and
            can wander under repeated re-linearisation (docs/full-geometry.md).

        registration_postures: With all six base parameters estimated, the static postures
            of the registration the run starts from (:func:`initial_registration`); 0: the
            controller starts at the nominal base and the desired path is planned there.
        true_compliance: Gravity compliances [rad/Nm] of the true arm by revolute chain joint
            (:class:`~adaptkin.sim.geometric_experiment.GeometricExperiment`'s): the true values
            of the selected ones, a deflection of the true arm alone for the others.
        compliance: Add every revolute chain joint's gravity compliance to the preset
            (``<joint>.compliance``, estimated online like the geometry; those the task cannot
            tell apart are held as the other dependent columns are).

    The parameters held, on 200 seeded configurations of the task's joints, stay at nominal:
    the experiment's ``estimated`` is the rest.

    Raises:
        InvalidArgument: An unknown ``excitation`` or ``online_parameters``.
    """
    frame = default_frame(nominal) if frame is None else frame
    parsed_axes = parse_axes(axes)
    names = list(params) if params else preset_names(nominal, frame, model, base, marker,
                                                     compliance)  # fmt: skip
    geometry = GeometricModel(nominal, frame, names)
    joint_names = (
        default_joints(nominal, frame, parsed_axes) if joints is None else parse_names(joints)
    )
    # more joints than axes: a redundant task, run by the pseudo-inverse law with a null space
    task = Task.create(
        nominal, frame, parsed_axes, joint_names, square=len(joint_names) <= len(parsed_axes)
    )
    translations = ParameterSet(nominal, preset_names(nominal, frame, "translations"))
    q0 = choose_start(nominal, translations, task, seed=seed)
    if excitation != "default":  # the design needs the identifiable combinations only
        translations = ParameterSet(
            nominal, analyse(nominal, translations, task, seed=seed).base_parameters
        )
    if online_parameters not in ONLINE_PARAMETERS:
        raise InvalidArgument(
            "online_parameters", f"one of {ONLINE_PARAMETERS}, got {online_parameters!r}"
        )
    held = (held_dependent if online_parameters == "identifiable" else held_shared)(
        geometry,
        random_configurations(nominal, task, 200, seed),
        0.1 if task.has_orientation else None,
    )
    estimated = [n for n in geometry.names if n not in held] if held else None
    weight = GeometricExperiment.orientation_weight
    information, source = None, None
    if excitation in ("designed", "active"):  # the full model's own information (at 0)
        information = GeometricInformation(geometry, task, orientation_weight=weight, seed=seed)
    if excitation == "active":  # the controller's model: its estimate and information
        own = GeometricModel(nominal, frame, estimated) if estimated else geometry
        source = GeometricSource(
            GeometricInformation(own, task, orientation_weight=weight, seed=seed)
        )
    trajectory = build_excitation(
        excitation, nominal, translations, task, q0, duration, seed=seed, rate=rate,
        information=information, active_source=source,
    )  # fmt: skip
    theta_true = perturbation(geometry, perturb, perturb_angle, seed)
    for joint, c in (true_compliance or {}).items():  # selected: a parameter's true value
        if f"{joint}.compliance" in geometry.names:
            theta_true[geometry.names.index(f"{joint}.compliance")] = c
    experiment = GeometricExperiment(
        estimated=estimated,
        geometry=geometry,
        theta_true=theta_true,
        task=task,
        excitation=trajectory,  # type: ignore[arg-type]  # a joint excitation: joint_sample
        settings=settings,
        relinearization=relinearization or RelinearizationSettings(),
        duration=duration,
        rate=rate,
        noise_std=noise_std,
        seed=seed,
        true_compliance=true_compliance,
    )
    start = initial_registration(geometry, experiment.theta_true, task, registration_postures,
                                 noise_std, seed, estimated, experiment.true_geometry)  # fmt: skip
    return experiment if start is None else replace(experiment, theta_initial=start)
