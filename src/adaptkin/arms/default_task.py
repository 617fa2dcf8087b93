r"""The task ``adaptkin simulate`` runs when the axes or the active joints are not given.

Control law (6) needs a square task: as many active joints as task axes. The chain from the root
to the frame has ``n`` moving one-DoF joints (:func:`adaptkin.arms.setup.chain_joints`); the
default task is

- ``n == 6``: the 6-D pose ``x,y,z,rx,ry,rz`` on the whole chain;
- ``n >= 3`` otherwise (5-joint and 7-joint arms): the 3-D position ``x,y,z`` on the 3 chain
  joints that condition it best;
- ``n < 3`` (e.g. the double pendulum): the ``n`` position axes the chain moves best, or if
  every such choice is singular, the ``n`` axes of all six (the double pendulum's frame ``link2``
  sits on joint 2's axis, so only joint 1 moves its position: ``y,rx``).

Given axes without joints: the chain if it has as many joints, else the best-conditioned subset
of the chain; a chain with fewer joints than axes is an error that names the axes that would work.

"Best conditioned" is the largest median, over ``samples`` seeded configurations of the chain
(uniform in the middle 60 % of each joint's range, :func:`adaptkin.model.starts.active_limits`),
of the smallest singular value of the nominal frame Jacobian's block (task rows x active
columns; ``LOCAL_WORLD_ALIGNED``, [m/rad] for position rows). Ties go to the subset listed first
(joints nearer the base, axes in ``x, y, z`` order).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.exceptions import InvalidTask
from adaptkin.model.robot import Robot
from adaptkin.model.starts import active_limits
from adaptkin.model.task import TASK_AXES, Task, parse_axes, parse_names

__all__ = ["DefaultTask", "default_task"]

_POSE = ("x", "y", "z", "rx", "ry", "rz")
_POSITION = ("x", "y", "z")


@dataclass(frozen=True)
class DefaultTask:
    """Axes and active joints of a square task, and how they were chosen.

    Attributes:
        axes: Task axes.
        joints: Active joints, as many as axes.
        note: One line saying what was chosen by default (empty when both were given).
    """

    axes: tuple[str, ...]
    joints: tuple[str, ...]
    note: str = ""


def _chain(robot: Robot, frame: str) -> list[str]:
    model = robot.model
    parent = int(model.frames[robot.frame_id(frame)].parentJoint)
    valid = set(robot.one_dof_joint_names)
    return [model.names[int(j)] for j in model.supports[parent][1:] if model.names[int(j)] in valid]


def _jacobians(robot: Robot, frame: str, chain: Sequence[str], samples: int, seed: int):  # type: ignore[no-untyped-def]
    """Frame Jacobians (samples, 6, len(chain)) on random chain configurations."""
    task = Task.create(robot, frame, "x", chain, square=False)
    lower, upper = active_limits(robot, task)
    centre, half = (lower + upper) / 2, 0.3 * (upper - lower)
    rng = np.random.default_rng(seed)
    model, data = robot.model, robot.model.createData()
    columns = list(task.v_indices)
    out = np.empty((samples, 6, len(chain)))
    for k in range(samples):
        q = task.configuration(centre + rng.uniform(-1, 1, size=centre.size) * half)
        J = pin.computeFrameJacobian(model, data, q, task.frame_id, pin.LOCAL_WORLD_ALIGNED)
        out[k] = J[:, columns]
    return out


def _score(J: np.ndarray, rows: Sequence[int], cols: Sequence[int]) -> float:
    block = J[:, list(rows)][:, :, list(cols)]
    return float(np.median(np.linalg.svd(block, compute_uv=False)[:, -1]))


def default_task(
    robot: Robot,
    frame: str,
    axes: str | Sequence[str] | None = None,
    joints: str | Sequence[str] | None = None,
    samples: int = 32,
    seed: int = 0,
) -> DefaultTask:
    """Complete a square task: default axes and joints as the module docstring says.

    Args:
        robot: The nominal robot.
        frame: Task frame.
        axes: Task axes, or None for the default of the chain.
        joints: Active joints, or None for the chain or its best-conditioned subset.
        samples: Configurations of the conditioning score.
        seed: Seed of those configurations.

    Raises:
        InvalidTask: The chain has no moving joint, or fewer joints than the given axes (the
            message names axes that would work).
        FrameNotFound: Unknown frame.
    """
    if axes is not None and joints is not None:
        return DefaultTask(parse_axes(axes), parse_names(joints))
    chain = _chain(robot, frame)
    n = len(chain)
    if n == 0:
        raise InvalidTask(f"no moving joint on the chain to {frame!r}; choose another --frame")
    if joints is not None:  # axes None, joints given: as many position/pose axes as joints
        names = parse_names(joints)
        chosen_axes = _POSE if len(names) == 6 else _POSITION[: len(names)]
        if len(names) > 6 or len(names) in (4, 5):
            raise InvalidTask(
                f"{len(names)} joints given without --axes; give as many axes, e.g. "
                "--axes x,y,z,rx,ry,rz for 6 joints or --axes x,y,z for 3"
            )
        return DefaultTask(
            parse_axes(chosen_axes), names, f"axes {','.join(chosen_axes)} (as many as joints)"
        )
    J = _jacobians(robot, frame, chain, samples, seed)
    if axes is None:
        if n == 6:
            note = f"default task: 6-D pose on the {n}-joint chain"
            return DefaultTask(_POSE, tuple(chain), note)
        if n >= 3:
            chosen = _best_joints(J, chain, (0, 1, 2))
            return DefaultTask(
                _POSITION,
                chosen,
                f"default task: 3-D position on joints {','.join(chosen)} of the {n}-joint "
                "chain (best conditioned; choose others with --joints, or --axes)",
            )
        rows = _best_axes(J, range(3), n) or _best_axes(J, range(6), n) or tuple(range(n))
        chosen_axes = tuple(TASK_AXES[r] for r in rows)
        return DefaultTask(
            chosen_axes,
            tuple(chain),
            f"default task: {','.join(chosen_axes)} on the {n}-joint chain (the axes it moves "
            "best, position first)",
        )
    parsed = parse_axes(axes)
    m = len(parsed)
    rows = tuple(TASK_AXES.index(a) for a in parsed)
    if n == m:
        if _score(J, rows, range(n)) <= 1e-9:
            best = _best_axes(J, range(3), n) or _best_axes(J, range(6), n)
            hint = f"; e.g. --axes {','.join(TASK_AXES[r] for r in best)}" if best else ""
            raise InvalidTask(
                f"the chain to {frame!r} ({','.join(chain)}) cannot move {','.join(parsed)} "
                f"independently (singular task Jacobian everywhere){hint}"
            )
        return DefaultTask(parsed, tuple(chain))
    if n < m:
        best = _best_axes(J, rows, n) or _best_axes(J, range(3), n) or _best_axes(J, range(6), n)
        suggestion = ",".join(TASK_AXES[r] for r in best or range(n))
        raise InvalidTask(
            f"the chain to {frame!r} has {n} joints ({','.join(chain)}) but the task has {m} "
            f"axes ({','.join(parsed)}); control law (6) needs as many joints as axes: use at "
            f"most {n} axes, e.g. --axes {suggestion}"
        )
    chosen = _best_joints(J, chain, rows)
    return DefaultTask(
        parsed,
        chosen,
        f"active joints {','.join(chosen)} of the {n}-joint chain (best conditioned for "
        f"{','.join(parsed)}; choose others with --joints)",
    )


def _best_joints(J: np.ndarray, chain: Sequence[str], rows: Sequence[int]) -> tuple[str, ...]:
    subsets = itertools.combinations(range(len(chain)), len(rows))
    best = max(subsets, key=lambda cols: _score(J, rows, cols))
    return tuple(chain[c] for c in best)


def _best_axes(J: np.ndarray, rows: Sequence[int], n: int) -> tuple[int, ...] | None:
    """The ``n`` of ``rows`` that the chain moves best, or None if every choice is singular."""
    scored = [(_score(J, r, range(J.shape[2])), r) for r in itertools.combinations(rows, n)]
    if not scored:
        return None
    score, best = max(scored, key=lambda item: item[0])
    return best if score > 1e-9 else None
