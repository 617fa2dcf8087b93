"""The example drivers' loader, and a synthetic TALOS contact session in figaroh-examples'
layout for the TALOS drivers' tests.

example-robot-data's ``talos_full_v2.urdf`` (installed with adaptkin; the same torso and left-arm
kinematics as figaroh-examples' copy) with a known full-model error on the nine logged joints
(2 mm, 3 mrad, 10 mrad), a board frame away from the URDF root (FIGAROH's TALOS start
``(-0.16, 0.047, 0.16)`` plus a turn) and a contact point 0.1 m below ``gripper_left_base_link``;
61 postures drawn in the real session's joint ranges, with its wrist joints 5-7 nearly still,
measured with 0.2 mm noise. The file starts with ``t`` (the recording time [s]), as the real one.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from adaptkin.calibration.geometric_fit import predict
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot, URDFWarning

TALOS_FRAME = "gripper_left_base_link"
TALOS_JOINTS = ("torso_1_joint", "torso_2_joint", *(f"arm_left_{i}_joint" for i in range(1, 8)))
#: the real session's joint ranges [rad], rounded out (docs/real-data.md, section 13)
TALOS_RANGES = ((-0.95, 0.37), (-0.16, 0.66), (-1.24, -0.41), (0.79, 1.9), (-0.71, 0.61),
                (-2.21, -0.8), (-0.03, 0.02), (-0.15, 0.13), (-0.36, 0.12))  # fmt: skip
TALOS_NOISE = 2e-4  # [m]
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "real"


@pytest.fixture(scope="session")
def load_example():
    """``load(name)``: the module ``examples/real/<name>.py`` (its folder's imports work)."""

    def load(name):
        spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module

    return load


def talos_urdf() -> Path:
    share = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(str(share)) / "talos_data" / "robots" / "talos_full_v2.urdf"


@pytest.fixture(scope="session")
def talos_session(tmp_path_factory):
    """``(urdf, csv, geometry, theta)``: the session's file and the truth that made it."""
    with pytest.warns(URDFWarning, match="gripper_left_inner_double_joint"):
        robot = Robot.from_urdf(talos_urdf())  # its grippers' mimic joints come first
    geometry = GeometricModel(robot, TALOS_FRAME, preset_names(robot, TALOS_FRAME, "full", True,
                                                               True))  # fmt: skip
    rng = np.random.default_rng(11)
    theta = np.zeros(geometry.size)
    sigma = {"translation": 2e-3, "rotation": 3e-3, "offset": 10e-3}
    for k, p in enumerate(geometry.parameters):
        if p.kind == "base":
            theta[k] = (-0.16, 0.047, 0.16, 0.02, -0.03, 0.05)[p.axis]
        elif p.kind == "marker":
            theta[k] = (0.0, 0.0, -0.1)[p.axis]
        elif p.owner in TALOS_JOINTS:
            theta[k] = rng.normal(0.0, sigma[p.kind])
    lower, upper = np.array(TALOS_RANGES).T
    angles = lower + (upper - lower) * rng.uniform(size=(61, len(TALOS_JOINTS)))
    x, _, _ = predict(geometry, theta, robot.configurations(TALOS_JOINTS, angles))
    x = x + rng.normal(0.0, TALOS_NOISE, x.shape)
    path = tmp_path_factory.mktemp("talos") / "talos_contact.csv"
    header = ["t", "x1", "y1", "z1", *TALOS_JOINTS]
    lines = [",".join(header)] + [
        ",".join(repr(float(v)) for v in (42.4 + 15.0 * k, *x[k], *angles[k])) for k in range(61)
    ]
    path.write_text("\n".join(lines) + "\n")
    return talos_urdf(), path, geometry, theta
