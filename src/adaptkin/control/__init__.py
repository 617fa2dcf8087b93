"""The controller: the estimator plus control law (6).

* :mod:`~adaptkin.control.controller`: :class:`AdaptiveController`, the streaming controller;
* :mod:`~adaptkin.control.settings`: :class:`ControllerSettings`, its gains and choices;
* :mod:`~adaptkin.control.law`: control law (6) and the tracking error (4) in numpy;
* :mod:`~adaptkin.control.state`: its saved state (the typed state's fields, settings, names);
* :mod:`~adaptkin.control.inputs`: checks of the step's inputs;
* :mod:`~adaptkin.control.geometric_controller`: :class:`GeometricController`, the full
  geometric model calibrated online (re-linearised);
* :mod:`~adaptkin.control.relinearization`: when it re-linearises.
"""
