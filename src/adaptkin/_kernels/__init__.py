"""Compiled (numba) kernels of the control step; private.

The public objects (:class:`adaptkin.control.controller.AdaptiveController`,
:class:`adaptkin.estimation.history_stack.HistoryStack`,
:class:`adaptkin.estimation.windows.WindowBuffer`,
:class:`adaptkin.estimation.robust.ResidualGate`,
:class:`adaptkin.model.regressor.KinematicRegressor`) keep their
state in numpy arrays and call these functions on them; the controller's step calls one fused
kernel (:func:`adaptkin._kernels.step.controller_step`) on views of a single buffer, so that a
step costs one call from Python besides the Pinocchio calls (docs/performance.md). Every kernel
is compiled once and cached on disk (``cache=True``).
"""
