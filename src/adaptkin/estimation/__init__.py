"""The estimator: window integrals, outlier gate, information, update law (11).

* :mod:`~adaptkin.estimation.estimator`: :class:`Estimator` and :class:`EstimatorSettings`, the
  one estimator of the controller and of log identification;
* :mod:`~adaptkin.estimation.windows`: window integrals (12)-(13) from positions;
* :mod:`~adaptkin.estimation.robust`: the outlier gate on window residuals;
* :mod:`~adaptkin.estimation.history_stack`: the history stack and the information sum;
* :mod:`~adaptkin.estimation.laws`: update law (11) and the projection in numpy.
"""
