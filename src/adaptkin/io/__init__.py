"""Files: measurement logs (CSV, ROS bags) and saved states (npz).

* :mod:`~adaptkin.io.logs`: :class:`MeasurementLog`, :func:`read_log`, :class:`LogWriter`;
* :mod:`~adaptkin.io.state_file`: saved controller states as ``.npz``;
* :mod:`~adaptkin.io.mocap`: motion-capture static postures to logs;
* :mod:`~adaptkin.io.rosbag`: joint states and tracker topics of ROS 1 / ROS 2 bags;
* :mod:`~adaptkin.io.alignment`: a bag's two streams aligned into a log at a latency.
"""
