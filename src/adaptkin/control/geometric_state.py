"""The full-model controller's saved state: what identifies the controller it belongs to.

:meth:`adaptkin.control.geometric_controller.GeometricController.state_dict` holds, besides
the entries made here (:func:`identity`), every non-scratch field of its
:class:`adaptkin._kernels.geometric_state.GeometricArrays` as ``arrays.<field>`` (the estimator's
as ``arrays.estimator.<field>``, the window ring in sample order; the linearisation maps are
rebuilt from ``arrays.lin_theta`` and must then equal the saved ones), the reservoir
(:class:`adaptkin.control.reservoir.Reservoir`), the linearisations the information was taken
under (``held_theta``), a rebuild in progress (``pending_*``) and the counters and times of
the re-linearisation rule. All values are numpy arrays, floats exact, no pickles
(:mod:`adaptkin.io.state_file`).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from typing import TYPE_CHECKING

import numpy as np

from adaptkin.control.relinearization import RelinearizationSettings
from adaptkin.control.settings import settings_json
from adaptkin.exceptions import InvalidArgument

if TYPE_CHECKING:
    from adaptkin._kernels.geometric_state import GeometricArrays
    from adaptkin.control.geometric_controller import GeometricController

__all__ = [
    "GEOMETRIC_FORMAT", "IDENTITY", "check_identity", "identity", "relinearization_of",
    "with_scale_fields",
]  # fmt: skip

#: ``format`` entry of a saved full-model controller state.
GEOMETRIC_FORMAT = "adaptkin.geometric_controller/1"
#: Entries that must match the controller a state is loaded into.
IDENTITY = (
    "format", "settings", "relinearization", "param_names", "axes", "joints", "frame",
    "orientation_weight", "update_interval",
)  # fmt: skip


def identity(controller: GeometricController) -> dict[str, np.ndarray]:
    """The :data:`IDENTITY` entries of ``controller`` (settings as JSON with exact floats)."""
    return {
        "format": np.array(GEOMETRIC_FORMAT),
        "settings": np.array(settings_json(controller.settings)),
        "relinearization": np.array(json.dumps(asdict(controller.relinearization))),
        "param_names": np.array(controller.geometry.names, dtype=str),
        "axes": np.array(controller.task.axes, dtype=str),
        "joints": np.array(controller.task.joints, dtype=str),
        "frame": np.array(controller.task.frame),
        "orientation_weight": np.array(controller.orientation_weight),
        "update_interval": np.array(controller.update_interval),
    }


def check_identity(own: dict[str, np.ndarray], state: dict[str, np.ndarray]) -> None:
    """Raise unless ``state`` belongs to the controller whose :func:`identity` is ``own``.

    Raises:
        InvalidArgument: An entry is missing or differs (named, with both values).
    """
    for key in IDENTITY:
        if key not in state:
            raise InvalidArgument("state", f"lacks {key!r}; not a full-model controller state")
        if not np.array_equal(np.asarray(state[key]), own[key]):
            raise InvalidArgument(
                "state", f"{key} differs: saved {state[key]!s}, this controller {own[key]!s}"
            )


def relinearization_of(state: dict[str, np.ndarray]) -> RelinearizationSettings:
    """The saved :class:`RelinearizationSettings`.

    Raises:
        ValueError, TypeError, KeyError: The entry is missing or unreadable.
    """
    return RelinearizationSettings(**json.loads(str(state["relinearization"])))


def with_scale_fields(
    state: dict[str, np.ndarray], arrays: GeometricArrays
) -> dict[str, np.ndarray]:
    """A state written before the compliances (no ``arrays.scale_*``) is one without them:
    its model had none, so the fields are the installed (empty) ones."""
    missing = {f"arrays.{k}": getattr(arrays, k) for k in ("scale_columns", "scale_values")}
    if any(k in state for k in missing) or len(arrays.scale_columns):
        return state
    return {**state, **{k: v.copy() for k, v in missing.items()}}
