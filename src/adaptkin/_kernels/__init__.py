"""Compiled (numba) kernels of the estimator and the control step; private to adaptkin.

* :mod:`~adaptkin._kernels.state`: the typed state (:class:`EstimatorArrays`,
  :class:`ControllerArrays`) and the ``structref`` views the kernels take;
* :mod:`~adaptkin._kernels.step`: the controller's step, :func:`controller_step`;
* :mod:`~adaptkin._kernels.estimator`: the estimator's step, :func:`estimator_observe`;
* :mod:`~adaptkin._kernels.windows`, :mod:`~adaptkin._kernels.gate`,
  :mod:`~adaptkin._kernels.information`, :mod:`~adaptkin._kernels.update`,
  :mod:`~adaptkin._kernels.control`, :mod:`~adaptkin._kernels.regressor`: one rule each (the
  window ring, the outlier gate, the stack and the sum, update law (11), law (6), the regressor
  products);
* :mod:`~adaptkin._kernels.geometry`, :mod:`~adaptkin._kernels.geometric_state`,
  :mod:`~adaptkin._kernels.geometric_step`: the full geometric model's prediction and
  Jacobians, the full-model controller's typed state and its step;
* :mod:`~adaptkin._kernels.linalg`: small dense linear algebra on caller-provided arrays.

Each equation's definition is a numpy function (:mod:`adaptkin.estimation.laws`,
:mod:`adaptkin.control.law`, :class:`adaptkin.model.regressor.Kinematics`); the kernels
implement the same equations on caller-provided arrays (outputs and scratch last), and
``tests/estimation/test_kernels.py`` holds each kernel to its definition. Every kernel is
compiled once and cached on disk (``cache=True``).
"""
