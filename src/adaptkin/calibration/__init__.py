"""Calibration: what the data can identify, identification from logs, validation, URDF export.

Modules:

* ``identifiability``: rank and base parameters of a selection for a task (absolute positions).
* ``batch``: robust batch least squares, ``robust_lstsq`` and ``subspace_fit``.
* ``identify_settings``: ``IdentifySettings``, the choices of identification from a log.
* ``streaming``: ``LearningLawEstimator``, the learning law alone over a log.
* ``log_identification``: ``identify_from_log``.
* ``log_validation``: ``validate_on_log``, the held-out check on another log.
* ``report``: ``write_identification``, the files and markdown report of an identification.
* ``validation``: ``validate_against_truth``, errors against the true arm of a simulation.
* ``urdf_export``: calibrated URDFs that keep everything else of their source (origins
  ``xyz`` and ``rpy``, folded joint offsets, a world link): the public entry points.
* ``urdf_origins``: the values of joint origins: checked, as URDF text, composed (folded
  offsets, ``origin_matrix``).
* ``urdf_splice``: the byte-for-byte edit of a URDF's text, checked against the lxml tree.
* ``frames_file``: ``frames.json``, the base pose and the marker of a calibration.
* ``geometric_fit``: the full model's batch fit (registration, pivoted-QR identifiability,
  Levenberg-Marquardt, robust rejection, priors).
* ``geometric_identification``: ``identify_geometry``, the full model from a log, priors by
  cross-validation, the model comparison.
* ``geometric_validation``: the full model against the true arm.
* ``information``: predicted accuracy from the information matrix of the identified
  combinations (standard deviations, held-out error).
* ``posture_design``: D-optimal static postures (greedy start, Fedorov exchange).
* ``posture_prior``: the pseudo-Bayesian design's draws of the true geometry, and the
  predicted held-out error under them.
* ``self_collision``: ``SelfCollision``, the URDF's collision geometry through Pinocchio.
* ``posture_plan``: what ``adaptkin plan`` computes (model, plan, evaluation, CSV).
* ``latency``: ``estimate_latency``, the latency of a ROS bag's measurements from a quick fit,
  and ``align_recording``.
"""
