"""Arms: any URDF arm, from the catalogue or a file, set up for a simulated identification.

Modules:

* ``catalogue``: the serial arms of example-robot-data (names, joints, frames, URDF paths).
* ``setup``: ``load_robot``, a perturbed true arm, ``arm_experiment`` and ``ArmSetup``.
* ``excitation``: the default desired trajectory, a reachable joint excitation.
* ``pipeline``: ``simulate_arm``, the ``adaptkin simulate`` pipeline as a function.
* ``cases``: the named cases of the benchmark and the accuracy study.
* ``geometric_setup``: ``geometric_arm_experiment``, a full-model online calibration.
* ``geometric_pipeline``: ``simulate_geometry``, ``adaptkin simulate --model`` as a function.
"""
