r"""Which selected parameters the measurements of a task can determine.

The task frame's world position is exactly affine in the translation parameters (see
:mod:`adaptkin.model.regressor`), ``x(q) = Y(q) phi + c(q)``. Over the configurations that the task
reaches (its active joints anywhere in their limits, every other joint locked at
``task.q_locked``), the parameters that the measured positions determine are those in the row space
of the stacked regressor

.. math::

    A = \begin{bmatrix} Y(q_1) \\ \vdots \\ Y(q_K) \end{bmatrix} \in \mathbb{R}^{m_p K \times p}
    \quad\text{(the task's position rows only)},

evaluated at ``K`` seeded random configurations. ``rank(A)`` is the number of identifiable
combinations. Orientation rows of ``Y`` are zero (rotations do not depend on translations), so
orientation axes add no information on ``phi``.

**Absolute positions, not window differences.** The window integrals of eqs. (12)-(13) see only
``Y(q_i) - Y(q_i')``; a translation of the arm's base moves every position by the same amount and
vanishes from them (the Panda's ``panda_hand`` with all 7 joints moving: rank 17 from positions,
14 from differences, :attr:`IdentifiabilityReport.rank_differences`). adaptkin therefore adds
absolute-position points ``(Y(q_i), x_i - c(q_i))`` to the history stack
(:attr:`adaptkin.control.controller.ControllerSettings.absolute_points`), so that the calibrated
model
predicts absolute positions.

**Base parameters by QR with column pivoting** (as FIGAROH does, keeping named parameters):
``A P = Q R``; the first ``r = rank(A)`` pivoted columns are the *base parameters*
``phi_b``, the others ``phi_r``. Their columns are combinations of the base ones,
``A_r = A_b K`` with ``K = A_b^+ A_r`` (exact over the whole reachable set, the regressor being
analytic in ``q``), so

.. math::

    Y \phi = Y_b (\phi_b + K \phi_r) .

Estimating only ``phi_b`` with ``phi_r`` kept at its nominal ``phi_r0``, the estimate converges to
the *identifiable combination* ``beta = phi_b + K (phi_r - phi_r0)``
(:meth:`IdentifiabilityReport.base_values`), and the model with ``(beta, phi_r0)`` predicts the
same positions as the truth at every reachable configuration. A stack built on ``phi_b`` can reach
``lambda_min > 0``; one built on all of ``phi`` never does while ``rank(A) < p``.

**Trees: representatives on the measured branch.** On a tree, a parameter can be shared with
other branches (the waist's origin moves both arms, :mod:`adaptkin.model.branches`). The pivoting
runs class by class in increasing :func:`~adaptkin.model.branches.branch_keys` (the number of
end links off the measured branch a parameter moves): first among the parameters local to the
branch, then, on what they leave undetermined (the columns projected off the span of those chosen),
among the shared ones. A shared parameter thus becomes a base parameter only when no local one can
carry its combination (it was selected and is needed: the waist moving in the task, or only the
waist selected); :attr:`IdentifiabilityReport.shared` names those and the end links they move. On a
chain every key is 0 and the pivoting is the plain one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from adaptkin.exceptions import InvalidArgument, NotIdentifiable
from adaptkin.model.branches import branch_keys, off_branch_links
from adaptkin.model.parameters import ParameterSet, all_parameters, moves_frame
from adaptkin.model.regressor import KinematicRegressor
from adaptkin.model.robot import Robot
from adaptkin.model.starts import active_limits
from adaptkin.model.task import Task

#: Singular values below ``RANK_TOLERANCE * sigma_max`` count as zero.
RANK_TOLERANCE = 1e-8


def chain_parameter_names(robot: Robot, frame: str) -> list[str]:
    """Every joint-origin translation on the chain from the root to ``frame`` (model order).

    These are the parameters whose placement change moves the frame: origins of the moving joints
    that support the frame's parent joint, and of the fixed joints between them and the frame.

    Raises:
        FrameNotFound: Unknown frame.
    """
    frame_id = robot.frame_id(frame)
    return [p.name for p in all_parameters(robot) if moves_frame(robot.model, p, frame_id)]


def random_configurations(robot: Robot, task: Task, samples: int, seed: int) -> np.ndarray:
    """Seeded uniform configurations (samples, nq) of the active joints in their limits.

    Unbounded joints are drawn in ``[-pi, pi]``; every other joint stays at ``task.q_locked``.
    """
    if int(samples) < 1:
        raise InvalidArgument("samples", f"must be >= 1 configuration, got {samples}")
    lower, upper = active_limits(robot, task)
    rng = np.random.default_rng(seed)
    active = rng.uniform(lower, upper, size=(samples, task.n_joints))
    return np.array([task.configuration(a) for a in active])


@dataclass(frozen=True)
class IdentifiabilityReport:
    """What the task's position measurements determine among the selected parameters.

    Attributes:
        parameter_names: The selection, order of ``phi`` (p,).
        frame, axes, joints: The task analysed.
        samples: Number of random configurations stacked.
        singular_values: Singular values of the stacked absolute-position regressor ``A``.
        rank: ``rank(A)``: identifiable combinations from absolute positions.
        rank_differences: Rank from position differences only (what window integrals see).
        base_parameters: The ``rank`` parameters chosen by QR pivoting, in selection order.
        unidentifiable: The others, kept at nominal; each is absorbed into the base ones by ``K``.
        invisible: Parameters whose regressor column is zero: they never move the frame's
            position on the task's reachable set (a subset of ``unidentifiable``).
        combination: ``K`` (rank, p - rank): ``beta = phi_b + K (phi_r - phi_r0)``.
        base_index, other_index: Indices of ``base_parameters`` / ``unidentifiable`` in ``phi``.
        shared: Base parameters shared with other branches of the tree -> the end links off the
            measured branch that their change moves (empty on a chain).
    """

    parameter_names: list[str]
    frame: str
    axes: tuple[str, ...]
    joints: tuple[str, ...]
    samples: int
    singular_values: np.ndarray
    rank: int
    rank_differences: int
    base_parameters: list[str]
    unidentifiable: list[str]
    invisible: list[str]
    combination: np.ndarray
    base_index: np.ndarray
    other_index: np.ndarray
    shared: dict[str, list[str]] = field(default_factory=dict)

    @property
    def identifiable(self) -> bool:
        """Whether every selected parameter is identifiable on its own."""
        return not self.unidentifiable

    def base_values(self, phi: Sequence[float] | np.ndarray, phi_nominal: np.ndarray) -> np.ndarray:
        """Identifiable combinations ``beta = phi_b + K (phi_r - phi_r0)`` (rank,) [m].

        Args:
            phi: Values of the whole selection (p,) [m], e.g. the true arm's.
            phi_nominal: Nominal values of the selection (p,) [m].
        """
        phi = np.asarray(phi, dtype=float)
        delta = phi[self.other_index] - np.asarray(phi_nominal)[self.other_index]
        return phi[self.base_index] + self.combination @ delta

    def full_values(self, beta: np.ndarray, phi_nominal: np.ndarray) -> np.ndarray:
        """The whole selection (p,) [m] with ``beta`` on the base parameters, nominal elsewhere."""
        phi = np.array(phi_nominal, dtype=float)
        phi[self.base_index] = beta
        return phi

    def lines(self) -> list[str]:
        """Human-readable summary: rank, the estimated combinations, what stays at nominal."""
        return [
            f"rank {self.rank} of {len(self.parameter_names)} parameters; estimated:",
            *(f"  {text}" for text in self.combination_texts()),
            "kept at nominal: " + (", ".join(self.unidentifiable) or "none"),
            *(
                f"shared with other branches: {name} (a change moves {', '.join(links)})"
                for name, links in self.shared.items()
            ),
        ]

    def combination_texts(self, threshold: float = 1e-9) -> list[str]:
        """One line per base parameter: ``"beta_j = phi_j + k * phi_r + ..."`` (deviations)."""
        lines = []
        for i, name in enumerate(self.base_parameters):
            terms = [
                f"{k:+.4g} d({self.unidentifiable[j]})"
                for j, k in enumerate(self.combination[i])
                if abs(k) > threshold
            ]
            lines.append(f"{name}" + (" " + " ".join(terms) if terms else ""))
        return lines

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary."""
        return {
            "frame": self.frame,
            "axes": list(self.axes),
            "joints": list(self.joints),
            "samples": self.samples,
            "parameters": self.parameter_names,
            "rank": self.rank,
            "rank_differences": self.rank_differences,
            "base_parameters": self.base_parameters,
            "unidentifiable": self.unidentifiable,
            "invisible": self.invisible,
            "combinations": self.combination_texts(),
            "shared": self.shared,
        }


def _rank(singular_values: np.ndarray) -> int:
    if singular_values.size == 0 or singular_values[0] <= 0:
        return 0
    return int(np.sum(singular_values > RANK_TOLERANCE * singular_values[0]))


def preferred_pivots(A: np.ndarray, rank: int, keys: np.ndarray, tolerance: float) -> np.ndarray:
    """``rank`` independent columns of ``A``, chosen by QR with column pivoting class by class.

    Classes in increasing ``keys`` (int (p,)): the pivoting runs on the class's columns projected
    off the span of the columns already chosen, and keeps as many as that projection's rank
    (singular values above ``tolerance``). One class: the plain pivoted QR.

    Returns:
        The chosen column indices, sorted (rank,).
    """
    chosen: list[int] = []
    basis = np.zeros((A.shape[0], 0))
    for key in np.unique(keys):
        if len(chosen) >= rank:
            break
        columns = np.flatnonzero(keys == key)
        residual = A[:, columns] - basis @ (basis.T @ A[:, columns])
        singular = np.linalg.svd(residual, compute_uv=False)
        count = min(int(np.sum(singular > tolerance)), rank - len(chosen))
        if count == 0:
            continue
        _, _, pivots = scipy.linalg.qr(residual, mode="economic", pivoting=True)
        chosen.extend(int(columns[k]) for k in pivots[:count])
        basis = np.linalg.qr(A[:, chosen])[0]
    if len(chosen) < rank:  # round-off at the class boundaries: complete by plain pivoting
        _, _, pivots = scipy.linalg.qr(A, mode="economic", pivoting=True)
        chosen.extend(int(k) for k in pivots if int(k) not in chosen)
        chosen = chosen[:rank]
    return np.sort(np.array(chosen, dtype=int))


def stacked_regressor(
    robot: Robot, parameters: ParameterSet, task: Task, samples: int = 200, seed: int = 0
) -> np.ndarray:
    """Absolute-position regressor ``A`` (m_p samples, p) stacked over random configurations.

    ``m_p`` is the number of the task's position axes (the rows the sensor measures).
    """
    regressor = KinematicRegressor(robot, parameters, task)
    rows = task.position_rows
    configurations = random_configurations(robot, task, samples, seed)
    return np.vstack([regressor.evaluate(q).Y[rows] for q in configurations]).reshape(
        -1, len(parameters)
    )


def analyse(
    robot: Robot,
    parameters: ParameterSet,
    task: Task,
    samples: int = 200,
    seed: int = 0,
) -> IdentifiabilityReport:
    """Identifiability of the selection for a task, from absolute positions.

    The task's position rows are stacked (what the sensor measures; orientation rows carry no
    information on translations). A task without position axes identifies nothing.

    Args:
        robot: Nominal robot.
        parameters: Selected parameters (built on ``robot``).
        task: Frame, active joints and locked configuration (its axes are reported only).
        samples: Random configurations of the active joints (uniform within the limits).
        seed: Seed of the configurations.

    Returns:
        The report (rank, base parameters, combinations, unidentifiable parameters).

    Raises:
        NotIdentifiable: No selected parameter can be identified (rank 0), or a selected
            parameter does not move the frame at all.
    """
    A = stacked_regressor(robot, parameters, task, samples, seed)
    names = parameters.names
    p = len(names)
    singular_values = np.linalg.svd(A, compute_uv=False)
    rank = _rank(singular_values)
    rows = A.shape[0] // samples
    differences = A.reshape(samples, rows, p)[1:] - A.reshape(samples, rows, p)[:1]
    rank_differences = _rank(np.linalg.svd(differences.reshape(-1, p), compute_uv=False))
    column_norms = np.linalg.norm(A, axis=0)
    scale = max(float(column_norms.max()), 1e-300)
    invisible = [n for n, c in zip(names, column_norms, strict=True) if c <= 1e-12 * scale]
    if rank == 0:
        raise NotIdentifiable(
            f"no selected parameter can be identified from the position of {task.frame!r} "
            f"on axes {','.join(task.axes)} with joints {','.join(task.joints)} moving",
            names,
            hint="select parameters of joint origins between the active joints and the frame, "
            "or move more joints",
        )
    keys = branch_keys(robot, parameters.parameters, task.frame)
    base_index = preferred_pivots(A, rank, keys, RANK_TOLERANCE * singular_values[0])
    other_index = np.array([k for k in range(p) if k not in set(base_index)], dtype=int)
    A_b, A_r = A[:, base_index], A[:, other_index]
    if other_index.size:
        combination = np.linalg.lstsq(A_b, A_r, rcond=None)[0]
    else:
        combination = np.zeros((rank, 0))
    return IdentifiabilityReport(
        parameter_names=names,
        frame=task.frame,
        axes=task.axes,
        joints=task.joints,
        samples=samples,
        singular_values=singular_values,
        rank=rank,
        rank_differences=rank_differences,
        base_parameters=[names[k] for k in base_index],
        unidentifiable=[names[k] for k in other_index],
        invisible=invisible,
        combination=combination,
        base_index=base_index,
        other_index=other_index,
        shared={
            names[k]: off_branch_links(robot, parameters.parameters[k], task.frame)
            for k in base_index
            if keys[k] > 0
        },
    )
