"""Calibration: what the data can identify, identification from logs, validation, URDF export.

Modules:

* ``identifiability``: rank and base parameters of a selection for a task (absolute positions).
* ``batch``: robust batch least squares, ``robust_lstsq`` and ``subspace_fit``.
* ``identify_settings``: ``IdentifySettings``, the choices of identification from a log.
* ``streaming``: ``LearningLawEstimator``, the learning law alone over a log.
* ``log_identification``: ``identify_from_log`` and the held-out check ``validate_on_log``.
* ``report``: ``write_identification``, the files and markdown report of an identification.
* ``validation``: ``validate_against_truth``, errors against the true arm of a simulation.
* ``urdf_export``: calibrated URDFs that keep everything else of their source.
"""
