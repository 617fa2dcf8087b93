"""UR3, full 6-D pose task of tool0 with all six joints.

Run: `python examples/arm_ur3_pose.py`
Writes examples_out/arm_ur3_pose/true.urdf and calibrated.urdf.
"""

from pathlib import Path

from adaptkin.arms.setup import arm_experiment, load_robot, validate_setup

out = Path("examples_out") / "arm_ur3_pose"
out.mkdir(parents=True, exist_ok=True)

# build: nominal arm from example-robot-data, a true arm perturbed by 5 mm per parameter
setup = arm_experiment(
    load_robot("ur3"),
    frame="tool0",
    axes="x,y,z,rx,ry,rz",
    joints=None,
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
