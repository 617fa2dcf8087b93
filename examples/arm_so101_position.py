"""SO-ARM101, 3-D position of the gripper frame with the first three joints.

Run: `python examples/arm_so101_position.py`
Writes examples_out/arm_so101_position/true.urdf and calibrated.urdf.
"""

from pathlib import Path

from adaptkin.arms.setup import arm_experiment, load_robot, validate_setup

out = Path("examples_out") / "arm_so101_position"
out.mkdir(parents=True, exist_ok=True)

# build: nominal arm from example-robot-data, a true arm perturbed by 5 mm per parameter
setup = arm_experiment(
    load_robot("so101"),
    frame="gripper_frame_link",
    axes="x,y,z",
    joints="shoulder_pan,shoulder_lift,elbow_flex",
    perturb=0.005,
    seed=0,
    duration=10.0,
    rate=500.0,
)
for line in setup.report.lines():
    print(line)

# run
result = setup.run()

# show
for line in validate_setup(setup, result.phi_final).lines():
    print(line)
setup.write_true_urdf(out / "true.urdf")
setup.write_calibrated_urdf(result.phi_final, out / "calibrated.urdf")
print(f"wrote {out}/true.urdf and calibrated.urdf")
