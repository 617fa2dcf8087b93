"""A torso with two arms: calibrate the left arm, leave the right one alone.

Run: `python examples/two_arm_torso.py` (from the repository root; a few seconds).

Only the left arm of tests/data/test_two_arm_torso.urdf is perturbed (5 mm per origin
translation) and its tool measured on a noise-free simulated log, the waist locked. Prints the
base parameters chosen, the left tool's and right tool's largest errors after identification
(every joint of the tree moving, waist included), and what the calibration would move off the
left arm if the waist's origin were selected in place of the left shoulder's. Then the same with
the full geometric model (origin rotations and joint offsets of the left arm perturbed too,
5 mrad): `identify_geometry` with the `full` preset of the left tool's chain, waist included.
"""

from pathlib import Path

import numpy as np

from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.calibration.identifiability import analyse, chain_parameter_names
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.model.branches import tree_configurations
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log

TORSO = Path(__file__).parents[1] / "tests" / "data" / "test_two_arm_torso.urdf"
nominal = Robot.from_urdf(TORSO)
left = ParameterSet(nominal, ["left_*"])
rng = np.random.default_rng(1)
true = left.apply(nominal, left.nominal + 0.005 * rng.standard_normal(len(left)))
task = Task.create(nominal, "left_tool", "x,y,z", "left_j1,left_j2,left_j3", square=False)
times = jittered_times(20.0, 50.0, seed=0)
q = excitation(times, np.array([0.0, 0.3, -0.5]), 1.0, seed=1)
log = simulate_log(true, task, times, q, SensorModel(noise_std=0.0, dropout=0.0, outliers=0))
configurations = tree_configurations(nominal, 100, seed=3)


def largest(a: Robot, b: Robot, frame: str) -> float:
    return max(
        float(np.linalg.norm(a.frame_position(c, frame) - b.frame_position(c, frame)))
        for c in configurations
    )


for label, patterns in (
    ("default selection (the left tool's chain)", chain_parameter_names(nominal, "left_tool")),
    ("waist selected in place of the left shoulder", ["waist.*", "left_j[23].*", "left_tool*"]),
):
    parameters = ParameterSet(nominal, patterns)
    report = analyse(nominal, parameters, task)
    ident = identify_from_log(nominal, parameters, task, log)
    calibrated = parameters.apply(nominal, ident.calibrated)
    print(f"{label}:")
    print(f"  base parameters: {', '.join(report.base_parameters)}")
    print(f"  left tool vs truth, max: {largest(calibrated, true, 'left_tool') * 1e3:.3g} mm")
    print(f"  right tool moved, max: {largest(calibrated, nominal, 'right_tool') * 1e3:.3g} mm")
    for motion in ident.off_branch:
        print(f"  reported off the measured branch: {motion.line()}")

geometry = GeometricModel(nominal, "left_tool", preset_names(nominal, "left_tool", "full"))
rng = np.random.default_rng(2)
theta_true = np.array([0.005 * rng.standard_normal() if n.startswith("left") else 0.0
                       for n in geometry.names])  # fmt: skip
true_full = geometry.robot_at(theta_true)
log_full = simulate_log(
    true_full, task, times, q, SensorModel(noise_std=0.0, dropout=0.0, outliers=0)
)
ident_full = identify_geometry(nominal, "left_tool", log_full, "full", base=False, marker=False,
                               prior_scales=(None,), compare=False)  # fmt: skip
calibrated_full = geometry.robot_at(ident_full.fit.theta)
waist = [n for n in ident_full.geometry.names if n.startswith("waist")]
chosen = [geometry.names[k] for k in ident_full.fit.identified]
print(f"full geometric model ({geometry.size} parameters, {len(chosen)} identified):")
print(f"  waist parameters identified: {[n for n in chosen if n in waist] or 'none'}")
print(f"  left tool vs truth, max: {largest(calibrated_full, true_full, 'left_tool') * 1e3:.3g} mm")
print(f"  right tool moved, max: {largest(calibrated_full, nominal, 'right_tool') * 1e3:.3g} mm")
print(f"  reported off the measured branch: {[m.line() for m in ident_full.off_branch] or 'none'}")
