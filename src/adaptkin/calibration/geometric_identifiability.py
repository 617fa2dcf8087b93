r"""Identifiability of the full geometric model on given (or random) configurations.

For a :class:`~adaptkin.model.geometric_model.GeometricModel` and configurations ``q_k``, the
stacked Jacobian of the measured quantities at ``theta`` (positions, and for a 6-D task the
orientation rows weighted by ``w_R`` [m/rad]) is reduced by QR with column pivoting, columns
scaled to unit norm (:func:`adaptkin.calibration.geometric_directions.identifiable_columns`):
the *base parameters* are the identified columns; every other parameter is *dependent* and
reported with the identified combination it moves with (to first order, changing it is the
same as changing that combination), and with which data would make it identifiable
(:func:`adaptkin.calibration.geometric_hints.dependent_hints`). The condition number is that of
the identified, unit-scaled columns. On a tree, the measured branch's own parameters are chosen
first (:func:`adaptkin.calibration.geometric_directions.branch_keys`).

The analysis is local: at ``theta`` (the nominal model by default, so the marker sits at the
task frame's origin unless the model's nominal marker is elsewhere) -- directions seen only
through a marker offset appear as dependent, with that hint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adaptkin.calibration.geometric_directions import (
    branch_keys,
    identifiable_columns,
    identified_columns,
    keeping_first,
    pivot_order,
)
from adaptkin.calibration.geometric_hints import dependent_hints, stacked_jacobian
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel

__all__ = [
    "GENERIC_MARKER",
    "GENERIC_TRANSLATION",
    "GeometricIdentifiability",
    "analyse_geometry",
    "combination_text",
    "held_dependent",
    "held_shared",
]

#: Offset [m] of every marker parameter at which :func:`held_dependent` analyses the model: a
#: generic point, so that directions seen only through a marker offset count as identifiable
#: (at the nominal marker, on the task frame's origin, they look dependent).
GENERIC_MARKER = 0.03

#: Standard deviation [m] of the seeded translations of every joint origin at which
#: :func:`held_dependent` analyses the model: a generic arm near the nominal, so that
#: directions the nominal's special geometry hides and any real arm's machining error opens
#: (the offset of a last joint whose axis passes through the nominal tool point) count as
#: identifiable. Rotations stay nominal: they separate directions only at second order (an
#: origin rotation about a joint's axis and the joint's offset), which the batch fit holds too.
GENERIC_TRANSLATION = 1e-3


@dataclass(frozen=True)
class GeometricIdentifiability:
    """What the measurements determine among the full model's selected parameters.

    Attributes:
        names: The selected parameters (p,).
        frame: The task frame.
        samples: Configurations stacked.
        orientation: Whether orientation rows were included.
        base_parameters: The identified parameters, in pivot order.
        dependent: ``{name: (combination text, hint)}`` for every other parameter.
        condition: Condition number of the identified, unit-scaled Jacobian.
    """

    names: list[str]
    frame: str
    samples: int
    orientation: bool
    base_parameters: list[str]
    dependent: dict[str, tuple[str, str]]
    condition: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready report."""
        return {
            "frame": self.frame,
            "samples": self.samples,
            "orientation": self.orientation,
            "parameters": self.names,
            "rank": len(self.base_parameters),
            "base_parameters": self.base_parameters,
            "condition_number": self.condition,
            "dependent": {
                name: {"moves_with": combo, "hint": hint}
                for name, (combo, hint) in self.dependent.items()
            },
        }


def combination_text(names: list[str], combination: dict[int, float]) -> str:
    """``"+0.71 a.x -0.7 b.y"``: a dependent column's unit-scaled combination of identified
    columns (or that it never moves the measured quantities)."""
    if not combination:
        return "never moves the measured quantities"
    return " ".join(f"{c:+.3g} {names[j]}" for j, c in combination.items())


def analyse_geometry(
    geometry: GeometricModel,
    q: np.ndarray,
    theta: np.ndarray | None = None,
    orientation: float | None = None,
    rcond: float = 1e-6,
    seed: int = 0,
) -> GeometricIdentifiability:
    """Identifiability of ``geometry``'s selection on configurations ``q`` (module docstring).

    Args:
        geometry: The model and its selected parameters.
        q: Configurations (K, nq).
        theta: Where to linearise (p,); default the nominal model (zeros).
        orientation: ``w_R`` [m/rad] to include orientation rows (6-D task); None: positions.
        rcond: Pivots below ``rcond`` times the largest mark a column as dependent.
        seed: Seed of the counterfactual configurations of the hints.

    Raises:
        InvalidArgument: ``q`` is not (K, nq) with K >= 1.
    """
    q = np.asarray(q, dtype=float)
    nq = geometry.robot.model.nq
    if q.ndim != 2 or q.shape[1] != nq or len(q) == 0:
        raise InvalidArgument("q", f"need configurations (K >= 1, {nq}), got {q.shape}")
    theta = np.zeros(geometry.size) if theta is None else geometry.check(theta)
    J = stacked_jacobian(geometry, theta, q, orientation)
    identified, dependent, combinations, condition = identifiable_columns(
        J, rcond, *pivot_order(geometry, q)
    )
    hints = dependent_hints(geometry, theta, q, identified, dependent, orientation, rcond, seed)
    names = geometry.names
    return GeometricIdentifiability(
        names=list(names),
        frame=geometry.frame,
        samples=len(q),
        orientation=orientation is not None,
        base_parameters=[names[k] for k in identified],
        dependent={
            names[k]: (combination_text(names, combinations.get(k, {})), hints[k])
            for k in dependent
        },
        condition=condition,
    )


def held_shared(
    geometry: GeometricModel,
    q: np.ndarray,
    orientation: float | None = None,
    rcond: float = 1e-6,
) -> list[str]:
    """The parameters shared with other branches of a tree (a non-zero
    :func:`~adaptkin.calibration.geometric_directions.branch_keys`) that measurements on ``q``
    (K, nq) leave dependent at the nominal model, the measured branch's own chosen first: what
    an online calibration holds at nominal so that it does not move the other branches. Empty
    on a serial chain."""
    keys = branch_keys(geometry)
    if not keys.any():
        return []
    dependent = _dependent(geometry, np.zeros(geometry.size), q, orientation, rcond)
    return [geometry.names[k] for k in dependent if keys[k] > 0]


def _dependent(
    geometry: GeometricModel, theta: np.ndarray, q: np.ndarray, orientation: float | None,
    rcond: float, opened: np.ndarray | None = None,
) -> list[int]:  # fmt: skip
    """The columns measurements on ``q`` leave dependent at ``theta``, with the batch fit's
    pivot order (:func:`~adaptkin.calibration.geometric_directions.pivot_order`). With
    ``opened`` (a
    nearby ``theta``), the columns identified at ``theta`` are kept as they are and those
    that become identified at ``opened`` only are added after them."""
    weights, keys = pivot_order(geometry, q)
    J = stacked_jacobian(geometry, theta, q, orientation)
    identified = identified_columns(J, rcond, weights, keys)
    dependent = sorted(set(range(geometry.size)) - set(identified))
    if opened is None or not dependent:
        return dependent
    J = stacked_jacobian(geometry, opened, q, orientation)
    # the representatives chosen at theta first, in any class
    identified = identified_columns(J, rcond, weights, keeping_first(keys, identified))
    return sorted(set(range(geometry.size)) - set(identified))


def held_dependent(
    geometry: GeometricModel,
    q: np.ndarray,
    orientation: float | None = None,
    rcond: float = 1e-6,
) -> list[str]:
    """Every parameter that measurements on ``q`` (K, nq) leave dependent on a generic arm
    near the nominal: what an online calibration holds at nominal when it estimates only the
    identified columns (``simulate --online-parameters identifiable``).

    The representatives are chosen as the batch fit chooses them (the measured branch's own,
    and base and marker, first) at the nominal model with the marker parameters at
    :data:`GENERIC_MARKER`; then the directions that the joint-origin translations seeded at
    :data:`GENERIC_TRANSLATION` open are added (exact duplicates, such as a joint's offset
    and its origin's rotation about the joint axis, stay duplicates there). On a serial chain
    this includes structurally unidentifiable parameters that :func:`held_shared` leaves
    estimated."""
    kinds = np.array([parameter.kind for parameter in geometry.parameters])
    theta = np.where(kinds == "marker", GENERIC_MARKER, 0.0)
    translations = kinds == "translation"
    opened = theta.copy()  # the same generic arm for every call
    opened[translations] = GENERIC_TRANSLATION * np.random.default_rng(0).standard_normal(
        int(translations.sum())
    )
    dependent = _dependent(geometry, theta, q, orientation, rcond, opened)
    return [geometry.names[k] for k in dependent]
