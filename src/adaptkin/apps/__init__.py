"""Tools built on the library (nothing outside ``apps`` imports them).

Modules:

* ``cli``: the ``adaptkin`` command group.
* ``cli_common``: options, error handling and run helpers shared by the commands.
* ``cli_simulate``: ``adaptkin paper`` and ``adaptkin simulate``.
* ``cli_robots``: ``adaptkin robots`` and ``adaptkin identifiability``.
* ``cli_identify``: ``adaptkin identify`` (``cli_sessions``: its ``--session`` form).
* ``cli_studies``: ``adaptkin bench`` and ``adaptkin accuracy``.
* ``bench``: the benchmark driver, memory probe and tables.
* ``bench_timing``: wall-clock timing of the step and of the Pinocchio floor.
* ``bench_parts``: the step's parts, its sub-kernels timed one by one from outside.
* ``accuracy``: the online estimate against batch least squares on the same data.
* ``peer``: FIGAROH's batch calibration beside adaptkin's.
"""
