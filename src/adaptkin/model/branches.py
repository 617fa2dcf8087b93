r"""Branches of a kinematic tree: what a parameter moves besides the measured chain.

On a tree (a torso with two arms, a head on a torso) the origin of a joint near the root is
*shared*: changing it moves every branch below it. Measurements of one frame ``F`` see the
origins on ``F``'s chain, but several of them are often only determined together (the waist's and
the left shoulder's origins, when the waist does not move, are one constant offset of the left
tool). Which one carries the identified combination is then a choice with consequences: put on the
waist, it moves the right arm too, which nothing measured.

Definitions used by the identifiability analysis (:mod:`adaptkin.calibration.identifiability`),
the log identification (:mod:`adaptkin.calibration.log_identification`) and their reports:

* the *measured branch* of ``F``: the frames on the chain from the root to ``F``, every frame
  below ``F`` (fingers after a tool) and every frame on ``F``'s own body (the frames attached
  to the same moving joint, as the UR5's ``ee_link`` beside ``tool0``: a change of the chain moves
  that body as a whole);
* an *end link*: a URDF link (Pinocchio ``BODY`` frame) from which no other link hangs;
* the *off-branch end links* of a parameter: the end links it moves (:func:`moves_frame`) that are
  not on ``F``'s measured branch. A parameter with none is *local* to the branch; the
  :func:`branch_keys` of a selection (how many off-branch end links each parameter moves) orders
  the preference for representatives, local first;
* :func:`off_branch_motion`: how far a changed model moves each off-branch end link, the world
  position difference ``||p_changed(q) - p_nominal(q)||`` [m] over seeded random configurations of
  every joint in its limits (``[-pi, pi]`` where unbounded).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from adaptkin.model.geometry_parameters import GeometryParameter
from adaptkin.model.parameters import GeometricParameter, moves_frame
from adaptkin.model.robot import Robot

__all__ = [
    "OFF_BRANCH_TOLERANCE",
    "BranchMotion",
    "branch_keys",
    "end_links",
    "geometry_branch_keys",
    "measured_branch",
    "off_branch_links",
    "off_branch_motion",
    "tree_configurations",
]

#: Displacements below this [m] count as "does not move" (round-off of a URDF round trip).
OFF_BRANCH_TOLERANCE = 1e-9


def _ancestors(model: pin.Model, frame_id: int) -> list[int]:
    """Frame indices from ``frame_id`` up the ``parentFrame`` chain to the root (inclusive)."""
    chain = [frame_id]
    while chain[-1] != 0:
        parent = int(model.frames[chain[-1]].parentFrame)
        if parent == chain[-1]:
            break
        chain.append(parent)
    return chain


def end_links(robot: Robot) -> list[int]:
    """Frame indices of the end links: ``BODY`` frames that are no other ``BODY`` frame's
    ancestor (model order)."""
    model = robot.model
    bodies = [k for k, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    inner: set[int] = set()
    for k in bodies:
        inner.update(a for a in _ancestors(model, k)[1:])
    return [k for k in bodies if k not in inner]


def measured_branch(robot: Robot, frame: str | int) -> set[int]:
    """Frame indices of ``frame``'s measured branch: its chain to the root, every frame below it
    and every frame on its body."""
    model = robot.model
    fid = robot.frame_id(frame) if isinstance(frame, str) else int(frame)
    body = int(model.frames[fid].parentJoint)
    branch = set(_ancestors(model, fid))
    branch.update(k for k, f in enumerate(model.frames) if int(f.parentJoint) == body)
    branch.update(k for k in range(len(model.frames)) if fid in _ancestors(model, k))
    return branch


def off_branch_links(robot: Robot, parameter: GeometricParameter, frame: str | int) -> list[str]:
    """Names of the end links that ``parameter`` moves off ``frame``'s measured branch."""
    branch = measured_branch(robot, frame)
    model = robot.model
    return [
        model.frames[k].name
        for k in end_links(robot)
        if k not in branch and moves_frame(model, parameter, k)
    ]


def branch_keys(
    robot: Robot, parameters: Sequence[GeometricParameter], frame: str | int
) -> np.ndarray:
    """Per parameter, the number of off-branch end links it moves (0: local to the branch);
    int (p,). Representatives of identified combinations are chosen in increasing key."""
    return np.array([len(off_branch_links(robot, p, frame)) for p in parameters], dtype=int)


def geometry_branch_keys(
    robot: Robot, parameters: Sequence[GeometryParameter], frame: str | int
) -> np.ndarray:
    """:func:`branch_keys` of the full geometric model's parameters
    (:mod:`adaptkin.model.geometry_parameters`): a chain joint's translation, rotation or zero
    offset moves every frame below that joint, so its key is the number of off-branch end links
    below the joint; the base pose (the URDF root in the tracker frame, not in the URDF) and the
    marker (on the measured frame) move no other branch of the URDF: key 0. int (p,)."""
    model = robot.model
    branch = measured_branch(robot, frame)
    off = [k for k in end_links(robot) if k not in branch]
    below: dict[str, int] = {}
    for parameter in parameters:
        owner = parameter.owner
        if parameter.kind in ("base", "marker") or owner in below:
            continue
        joint = next(
            k for t in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)
            if model.existFrame(owner, t) for k in [int(model.getFrameId(owner, t))]
        )  # fmt: skip
        below[owner] = sum(1 for k in off if joint in _ancestors(model, k))
    return np.array(
        [0 if p.kind in ("base", "marker") else below[p.owner] for p in parameters], dtype=int
    )


def tree_configurations(robot: Robot, samples: int, seed: int) -> np.ndarray:
    """Seeded uniform configurations (samples, nq) of every joint of the tree in its limits
    (``[-pi, pi]`` where unbounded; continuous joints as ``(cos, sin)``)."""
    model = robot.model
    lower = np.maximum(model.lowerPositionLimit, -np.pi)
    upper = np.minimum(model.upperPositionLimit, np.pi)
    rng = np.random.default_rng(seed)
    q = np.repeat(robot.neutral()[None, :], int(samples), axis=0)
    for joint in model.joints[1:]:
        i, nq = joint.idx_q, joint.nq
        if nq == 1:
            q[:, i] = rng.uniform(lower[i], upper[i], size=len(q))
        elif nq == 2:
            angle = rng.uniform(-np.pi, np.pi, size=len(q))
            q[:, i], q[:, i + 1] = np.cos(angle), np.sin(angle)
    return q


@dataclass(frozen=True)
class BranchMotion:
    """How far a changed model moves one off-branch end link.

    Attributes:
        link: End link name.
        rms: RMS of ``||p_changed(q) - p_nominal(q)||`` over the configurations [m].
        max: Its maximum [m].
    """

    link: str
    rms: float
    max: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready values (lengths in [m])."""
        return {"link": self.link, "rms_m": self.rms, "max_m": self.max}

    def line(self) -> str:
        """``"right_tool: RMS 7.91 mm, max 8.02 mm"``."""
        return f"{self.link}: RMS {self.rms * 1e3:.4g} mm, max {self.max * 1e3:.4g} mm"


def off_branch_motion(
    nominal: Robot,
    changed: Robot,
    frame: str,
    samples: int = 100,
    seed: int = 0,
    tolerance: float = OFF_BRANCH_TOLERANCE,
) -> list[BranchMotion]:
    """End links off ``frame``'s measured branch that ``changed`` moves relative to ``nominal``.

    Both robots have the same structure (``changed`` is ``nominal`` with other origins, e.g. the
    calibrated model). Every joint of the tree moves (:func:`tree_configurations`).

    Returns:
        One :class:`BranchMotion` per off-branch end link whose largest displacement exceeds
        ``tolerance`` [m], largest first; empty when the change stays on the measured branch.
    """
    branch = measured_branch(nominal, frame)
    links = [k for k in end_links(nominal) if k not in branch]
    if not links:
        return []
    model_a, model_b = nominal.model, changed.model
    data_a, data_b = model_a.createData(), model_b.createData()
    distances = np.zeros((samples, len(links)))
    for s, q in enumerate(tree_configurations(nominal, samples, seed)):
        pin.framesForwardKinematics(model_a, data_a, q)
        pin.framesForwardKinematics(model_b, data_b, q)
        for j, k in enumerate(links):
            distances[s, j] = np.linalg.norm(data_b.oMf[k].translation - data_a.oMf[k].translation)
    motions = [
        BranchMotion(
            model_a.frames[k].name,
            float(np.sqrt(np.mean(distances[:, j] ** 2))),
            float(distances[:, j].max()),
        )
        for j, k in enumerate(links)
        if distances[:, j].max() > tolerance
    ]
    return sorted(motions, key=lambda m: -m.max)
