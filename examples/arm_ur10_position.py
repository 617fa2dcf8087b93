"""UR10, 3-D position of tool0 with the first three joints (wrist locked).

Run: `python examples/arm_ur10_position.py`
Writes examples_out/arm_ur10_position/true.urdf and calibrated.urdf.
"""

from pathlib import Path

from adaptkin.arms.setup import arm_experiment, load_robot, validate_setup

out = Path("examples_out") / "arm_ur10_position"
out.mkdir(parents=True, exist_ok=True)

# build: nominal arm from example-robot-data, a true arm perturbed by 5 mm per parameter
setup = arm_experiment(
    load_robot("ur10"),
    frame="tool0",
    axes="x,y,z",
    joints="shoulder_pan_joint,shoulder_lift_joint,elbow_joint",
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
