"""Files: measurement logs (CSV) and saved states (npz).

* :mod:`~adaptkin.io.logs`: :class:`MeasurementLog`, :func:`read_log`, :class:`LogWriter`;
* :mod:`~adaptkin.io.state_file`: saved controller states as ``.npz``;
* :mod:`~adaptkin.io.mocap`: motion-capture static postures to logs.
"""
