"""A rebuild of the full model's information at a new linearisation, spread over control steps
(:mod:`adaptkin.control.geometric_controller`, "Re-linearisation").

At the new linearisation ``theta_L`` every reservoir point ``(q_i, x_i, R_i)`` gets its
regressor ``Y_i = Y(q_i; theta_L)`` and net measurement ``x_net_i = r_i + Y_i theta_L`` on the
task rows (position residual [m], orientation residual ``w_R log3(R_i R(q_i; theta_L)^T)``), and

.. math::  S = \\sum_i Y_i^T Y_i, \\qquad b = \\sum_i Y_i^T x_{net,i}

are summed a few points per control step (:meth:`Rebuild.advance`): at least ``chunk`` and
``ceil(left / steps left)``, so that the rebuild ends within ``rebuild_steps`` steps however many
points the reservoir holds (it gains one a step meanwhile). The controller's estimate follows
the old information until :meth:`Rebuild.advance` says every point is in.
"""

from __future__ import annotations

import numpy as np

from adaptkin._kernels.geometric_state import GeometricArrays, geometric_struct
from adaptkin._kernels.geometric_step import accumulate_points
from adaptkin.control.reservoir import Reservoir
from adaptkin.model.geometric_model import Linearization

__all__ = ["Rebuild", "install_maps"]


def install_maps(arrays: GeometricArrays, lin: Linearization) -> None:
    """Make ``lin`` the linearisation of ``arrays``: its kernel maps, ``theta_L`` and the
    compliances' columns (their torques zero until the next step's pass,
    :meth:`~adaptkin.model.geometric_model.Linearization.step_pass`)."""
    maps = lin.maps
    for name in maps._fields:
        setattr(arrays, name, np.array(getattr(maps, name)))
    arrays.lin_theta = lin.theta.copy()
    arrays.scale_columns = lin.scaled_columns
    arrays.scale_values = np.zeros(len(arrays.scale_columns))


class Rebuild:
    """The information of the reservoir's points at ``lin``, summed over control steps.

    Args:
        lin: The new linearisation.
        template: The controller's kernel arrays: the rebuild's own arrays share their
            estimator and copy their task rows and configuration, with ``lin``'s maps.
        first: A configuration (1, nq) to build ``lin``'s compiled passes on now (their
            compile and check, not during a control step).

    Attributes:
        S, b: The sums so far ((p, p), (p,)).
        next: Reservoir points summed so far (the first ``next``).
        steps: Control steps taken so far.
    """

    def __init__(self, lin: Linearization, template: GeometricArrays, first: np.ndarray) -> None:
        p = lin.geometry.size
        arrays = GeometricArrays.allocate(template.estimator, template.rows, template.vcols, p,
                                          lin.model.nv)  # fmt: skip
        arrays.config[:] = template.config
        install_maps(arrays, lin)
        self.lin, self.arrays = lin, arrays
        self.S, self.b = np.zeros((p, p)), np.zeros(p)
        self.next = 0
        self.steps = 0
        self._struct = geometric_struct(arrays)
        lin.frame_passes(first)

    def advance(self, reservoir: Reservoir, chunk: int, rebuild_steps: int) -> bool:
        """Sum the next reservoir points (module docstring); True once every point is in."""
        start = self.next
        steps_left = max(1, rebuild_steps - self.steps)
        self.steps += 1
        stop = min(reservoir.count, start + max(chunk, -(-(reservoir.count - start) // steps_left)))
        if stop > start:
            # the points' poses and regressors in one compiled call (no q-Jacobians needed)
            Hs, Ks, scales = self.lin.deflected_passes(reservoir.q[start:stop])
            accumulate_points(
                self._struct, np.empty((stop - start, 6, 0)), Ks, Hs, reservoir.x[start:stop],
                reservoir.R[start:stop], self.S, self.b, scales,
            )  # fmt: skip
            self.next = stop
        return self.next >= reservoir.count
