"""Simulation: closed-loop runs on a simulated true arm, their record, simulated logs.

Modules:

* ``experiment``: ``Experiment``, a true arm driven by the adaptive controller.
* ``trajectories``: desired trajectories (the paper's circle, a joint excitation).
* ``presets``: the paper's 2-link experiment (Sec. V).
* ``run_result``: ``RunResult`` and the ``run.npz`` schema.
* ``simulated_log``: tracker logs recorded on a simulated arm (noise, dropouts, glitches).
* ``simulated_bag``: ROS bags recorded on a simulated arm (two clocks, a late tracker, a gap).
* ``geometric_experiment``: ``GeometricExperiment``, a full-model online calibration run.
"""
