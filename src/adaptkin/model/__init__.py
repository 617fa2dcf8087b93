"""The robot and what is identified on it.

* :mod:`~adaptkin.model.robot`: :class:`Robot`, a kinematic tree from URDF;
* :mod:`~adaptkin.model.task`: :class:`Task`, frame x axes x active joints;
* :mod:`~adaptkin.model.parameters`: translation parameters of joint origins;
* :mod:`~adaptkin.model.regressor`: their regressor ``x = Y phi + c``, ``W = B tau``;
* :mod:`~adaptkin.model.starts`: a well-conditioned start;
* :mod:`~adaptkin.model.geometry_parameters`: the full model's parameters (rotations, offsets,
  base, marker);
* :mod:`~adaptkin.model.geometric_model`: the full model's prediction and Jacobians.
"""
