"""A controller's saved state: the typed state's fields, the settings and the names.

The state is :class:`adaptkin._kernels.state.ControllerArrays` (the estimator's nested as
``estimator.*``), written field by field (:func:`adaptkin._kernels.state_dict.arrays_to_dict`); the
settings (JSON with exact floats) and the parameter, axis, joint and frame names identify the
controller it may be loaded into.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from adaptkin._kernels.state_dict import arrays_from_dict, arrays_to_dict
from adaptkin.control.settings import settings_json
from adaptkin.exceptions import InvalidArgument
from adaptkin.io.state_file import write_state_file

if TYPE_CHECKING:
    from adaptkin.control.controller import AdaptiveController

__all__ = ["STATE_FORMAT", "SavedState", "controller_state", "restore_controller"]

#: ``format`` entry of a saved controller state.
STATE_FORMAT = "adaptkin.controller/2"
#: Entries of a saved state that must match the controller it is loaded into.
IDENTITY = ("format", "settings", "param_names", "axes", "joints", "frame")


def controller_state(controller: AdaptiveController) -> dict[str, np.ndarray]:
    """Everything needed to resume bit for bit.

    All values are numpy arrays (settings as a JSON string whose floats use ``repr``), so the
    dict can be written with ``np.savez`` and restored exactly.
    """
    return {
        "format": np.array(STATE_FORMAT),
        "settings": np.array(settings_json(controller.settings)),
        "param_names": np.array(controller.parameters.names, dtype=str),
        "axes": np.array(controller.task.axes, dtype=str),
        "joints": np.array(controller.task.joints, dtype=str),
        "frame": np.array(controller.task.frame),
        **arrays_to_dict(controller.arrays),
    }


def restore_controller(controller: AdaptiveController, state: dict[str, np.ndarray]) -> None:
    """Load ``state`` (from :func:`controller_state`) into ``controller``.

    Raises:
        InvalidArgument: The state belongs to another task, parameter set or settings, lacks a
            field or holds one of another shape, or a non-finite estimate (nothing is changed
            then).
    """
    own = controller_state(controller)
    for key in IDENTITY:
        if key not in state:
            raise InvalidArgument("state", f"lacks {key!r}; not a controller state")
        if not np.array_equal(np.asarray(state[key]), own[key]):
            raise InvalidArgument(
                "state", f"{key} differs: saved {state[key]!s}, this controller {own[key]!s}"
            )
    for key in ("estimator.phi", "estimator.phi_initial", "estimator.lower"):
        if key in state and not np.all(np.isfinite(np.asarray(state[key], dtype=float))):
            raise InvalidArgument("state", f"{key} holds non-finite values: {state[key]}")
    problems = arrays_from_dict(controller.arrays, state)
    if problems:
        raise InvalidArgument("state", "; ".join(problems))
    controller.estimator.load_state_dict(arrays_to_dict(controller.arrays.estimator))
    controller.rebuild_kernel_state()


class SavedState:
    """:class:`~adaptkin.control.controller.AdaptiveController`'s state methods: the state as a
    dict of arrays, restored into a controller of the same names and settings, and written to
    an ``.npz`` file."""

    def state_dict(self: AdaptiveController) -> dict[str, np.ndarray]:  # type: ignore[misc]
        """Everything needed to resume bit for bit (:func:`controller_state`): every field of
        the typed state, the settings and names."""
        return controller_state(self)

    def load_state_dict(self: AdaptiveController, state: dict[str, np.ndarray]) -> None:  # type: ignore[misc]  # noqa: E501
        """Restore a :meth:`state_dict` of a controller with the same names and settings
        (:func:`restore_controller`; raises :class:`~adaptkin.exceptions.InvalidArgument` and
        changes nothing when it does not fit)."""
        restore_controller(self, state)

    def save(self: AdaptiveController, path: str | Path) -> Path:  # type: ignore[misc]
        """Write :meth:`state_dict` to an ``.npz`` file (exact floats)."""
        return write_state_file(path, self.state_dict())
