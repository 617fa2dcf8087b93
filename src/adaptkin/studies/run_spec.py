r"""One run of a study: every input of one seeded simulation, as a frozen record.

A :class:`RunSpec` names the arm by catalogue name or URDF path (never a loaded model, so that it
travels to a worker as a few strings and numbers), the task, the parameter selection and every
factor a study may vary. Two runs with the same fields give the same row
(:func:`adaptkin.studies.run_one.run_one`), so the fields also name the run: :attr:`RunSpec.run_id`
is a hash of them.

Factors (units in brackets; the defaults are those of ``adaptkin simulate`` for arms):

========================  =========================================================  =========
field                     meaning                                                    default
========================  =========================================================  =========
``perturb``               true arm: every selected parameter ``phi_0 + perturb N``   0.005 [m]
``initial_error``         initial estimate: ``beta_0 + initial_error N`` (seeded)    0 [m]
``noise_std``             tracker noise per position axis                            0 [m]
``glitch_rate``           fraction of samples that are tracker glitches              0
``glitch_size``           glitch magnitude (``U(1, 3)`` times it)                    0.01 [m]
``outlier_ratio``         the estimator's residual gate ratio (0: off)               0
``rate``                  control rate                                               1000 [Hz]
``control_gain``          ``K_e`` of control law (6)                                 1.5 [1/s]
``adaptation_gain``       ``Gamma`` of update law (11)                               0.5
``learning_gain``         ``k_cl`` of update law (11)                                1e4
``estimator``             ``"sum"`` (information sum) or ``"stack"`` (history stack) "sum"
``window``                window ``dt_w`` of the integrals (12)-(13)                 0.01 [s]
``duration``              run length                                                 5 [s]
``amplitude``             peak joint excursion of the excitation                     0.6 [rad]
``frequency_scale``       factor on the excitation's base frequencies                1
``seed``                  seed of the truth, start, excitation, noise, held-out set  0
``model``                 ``"translations"``, or the full geometric model            "translations"
                          ``"offsets"`` / ``"full"`` (re-linearised online,
                          :mod:`adaptkin.studies.run_geometric`)
``perturb_angle``         full model: true origin rotations and joint offsets        0.005 [rad]
                          (``--perturb-angle``)
========================  =========================================================  =========

The full model runs the information sum only, and has no glitch, excitation-shape or initial-
error factor: a run of it that sets ``estimator = "stack"``, ``glitch_rate``, ``initial_error``,
``amplitude`` or ``frequency_scale`` away from their defaults is refused. A translation run's
:attr:`RunSpec.run_id` does not hash ``model`` and ``perturb_angle`` (it is the id it had before
they existed).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from adaptkin.exceptions import InvalidArgument

__all__ = ["ARM_FIELDS", "FACTORS", "RunSpec"]

#: Fields that describe the arm, task and model (from a spec's ``[[arms]]`` entries).
ARM_FIELDS = ("arm", "robot", "urdf", "package_dirs", "frame", "axes", "joints", "params")
#: Choices of the string factors.
_CHOICES = {"estimator": ("sum", "stack"), "model": ("translations", "offsets", "full")}
#: Factors the full geometric model does not have, with their defaults.
_TRANSLATION_ONLY = {
    "estimator": "sum", "glitch_rate": 0.0, "initial_error": 0.0, "amplitude": 0.6,
    "frequency_scale": 1.0,
}  # fmt: skip
#: Numeric factors and their lower bound: (name, bound, strict).
_NUMBERS = (
    ("perturb", 0.0, False),
    ("initial_error", 0.0, False),
    ("noise_std", 0.0, False),
    ("glitch_rate", 0.0, False),
    ("glitch_size", 0.0, False),
    ("outlier_ratio", 0.0, False),
    ("rate", 0.0, True),
    ("control_gain", 0.0, True),
    ("adaptation_gain", 0.0, True),
    ("learning_gain", 0.0, False),
    ("window", 0.0, True),
    ("duration", 0.0, True),
    ("amplitude", 0.0, True),
    ("frequency_scale", 0.0, True),
    ("timeout", 0.0, True),
    ("perturb_angle", 0.0, False),
)


@dataclass(frozen=True)
class RunSpec:
    """Every input of one study run (see the module docstring for the factors).

    Attributes:
        arm: Label of the arm entry in the study (a column to group by).
        robot: Catalogue name (``adaptkin robots``), or "" when ``urdf`` is given.
        urdf: Path of a URDF file (absolute), or "".
        package_dirs: ``package://`` search folders of the URDF, comma-separated.
        frame: Task frame; "" for the robot's default.
        axes: Task axes, e.g. ``"x,y,z"``.
        joints: Active joints, comma-separated; "" for the chain.
        params: Parameter names or glob patterns, comma-separated; "" for every joint-origin
            translation on the chain (the model: translations, base parameters estimated).
        timeout: Wall-time limit of the simulation [s]; a longer run is stopped and its row
            carries the error.
        model, perturb_angle: The model (``translations``, ``offsets``, ``full``) and, for the
            full model, the true arm's angle perturbation [rad] (module docstring).
    """

    arm: str = "arm"
    robot: str = ""
    urdf: str = ""
    package_dirs: str = ""
    frame: str = ""
    axes: str = "x,y,z"
    joints: str = ""
    params: str = ""
    perturb: float = 0.005
    initial_error: float = 0.0
    noise_std: float = 0.0
    glitch_rate: float = 0.0
    glitch_size: float = 0.01
    outlier_ratio: float = 0.0
    rate: float = 1000.0
    control_gain: float = 1.5
    adaptation_gain: float = 0.5
    learning_gain: float = 1e4
    estimator: str = "sum"
    window: float = 0.01
    duration: float = 5.0
    amplitude: float = 0.6
    frequency_scale: float = 1.0
    seed: int = 0
    timeout: float = 600.0
    model: str = "translations"
    perturb_angle: float = 0.005

    def __post_init__(self) -> None:
        if bool(self.robot) == bool(self.urdf):
            raise InvalidArgument(
                "robot", f"give exactly one of robot (a catalogue name) or urdf (a path): {self}"
            )
        for name, choices in _CHOICES.items():
            if getattr(self, name) not in choices:
                raise InvalidArgument(
                    name, f"must be one of {', '.join(choices)}, got {getattr(self, name)!r}"
                )
        for name, bound, strict in _NUMBERS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidArgument(name, f"must be a number, got {value!r}")
            if not np.isfinite(value) or value < bound or (strict and value == bound):
                relation = ">" if strict else ">="
                raise InvalidArgument(name, f"must be finite and {relation} {bound}, got {value}")
        if not self.glitch_rate < 1:
            raise InvalidArgument("glitch_rate", f"must be < 1, got {self.glitch_rate}")
        if self.outlier_ratio != 0 and not self.outlier_ratio > 1:
            raise InvalidArgument(
                "outlier_ratio", f"must be 0 (off) or > 1, got {self.outlier_ratio}"
            )
        if self.model != "translations":
            for name, default in _TRANSLATION_ONLY.items():
                if getattr(self, name) != default:
                    raise InvalidArgument(
                        name, f"applies to the translation model only (model = {self.model!r} "
                        f"takes {default!r}), got {getattr(self, name)!r}",
                    )  # fmt: skip
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidArgument("seed", f"must be an integer >= 0, got {self.seed!r}")
        # store numbers as floats so that equal runs hash equally (5 and 5.0)
        for name, _, _ in _NUMBERS:
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def run_id(self) -> str:
        """12 hex digits naming the run: a hash of every input (``timeout`` excluded)."""
        inputs = self.inputs()
        inputs.pop("timeout")
        if self.model == "translations":  # the id of a translation run from before the model
            inputs.pop("model")
            inputs.pop("perturb_angle")
        text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def inputs(self) -> dict[str, Any]:
        """Every field by name (the input columns of the study's table)."""
        return asdict(self)

    @classmethod
    def from_inputs(cls, values: dict[str, Any]) -> RunSpec:
        """The run whose :meth:`inputs` are (a superset of) ``values`` (e.g. a table row)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


#: The factors a study may vary (every field but the arm's).
FACTORS = tuple(f.name for f in fields(RunSpec) if f.name not in (*ARM_FIELDS, "timeout"))
