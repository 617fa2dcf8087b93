"""Franka Panda, 3-D position of panda_hand with joints 1, 2 and 4.

Run: `python examples/arm_panda_position.py`
Writes examples_out/arm_panda_position/true.urdf and calibrated.urdf.
"""

from pathlib import Path

from adaptkin.arms.setup import arm_experiment, load_robot, validate_setup

out = Path("examples_out") / "arm_panda_position"
out.mkdir(parents=True, exist_ok=True)

# build: nominal arm from example-robot-data, a true arm perturbed by 5 mm per parameter
setup = arm_experiment(
    load_robot("panda"),
    frame="panda_hand",
    axes="x,y,z",
    joints="panda_joint1,panda_joint2,panda_joint4",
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
