"""The run.npz of simulate --model full reads as a log, and identify recovers the true arm from
it (z1: a link named as a joint frame, the case that used to fail in the model's linearisation)."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.arms.geometric_pipeline import simulate_geometry
from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.calibration.geometric_validation import held_out_rms
from adaptkin.exceptions import LogFormatError
from adaptkin.io.logs import read_log
from adaptkin.model.robot import Robot


def test_a_full_model_run_is_a_log_identify_calibrates_from(tmp_path):
    entry = get_robot("z1")
    nominal = Robot.from_urdf(entry.urdf_path)
    simulation = simulate_geometry(nominal, "gripperStator", "x,y,z,rx,ry,rz", None, "full",
                                   base=True, marker=True, duration=4.0, rate=250.0,
                                   batch=False)  # fmt: skip
    simulation.write(tmp_path)
    log = read_log(tmp_path / "run.npz", robot=nominal)
    assert log.axes == ("x", "y", "z", "rx", "ry", "rz")
    assert log.joints == tuple(nominal.one_dof_joint_names)
    run = simulation.run
    np.testing.assert_allclose(log.x[:, :3], run.x)
    np.testing.assert_allclose(nominal.configurations(log.joints, log.q), run.q, atol=1e-12)
    ident = identify_geometry(nominal, "gripperStator", log, prior_scales=(None,),
                              compare=False)  # fmt: skip
    geometry = simulation.experiment.geometry
    assert ident.geometry.names == geometry.names
    # noise-free run: the identified combinations are the truth's, over held-out configurations
    assert held_out_rms(geometry, ident.fit.theta, run.theta_true, simulation.held_out_q) < 1e-6
    with pytest.raises(LogFormatError, match="pass the robot"):
        read_log(tmp_path / "run.npz")
