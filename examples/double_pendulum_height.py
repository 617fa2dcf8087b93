"""Double pendulum, 1-D height of link2 with joint 1 (link2 sits on joint 2's axis).

Run: `python examples/double_pendulum_height.py`
Writes examples_out/double_pendulum_height/true.urdf and calibrated.urdf.
"""

from pathlib import Path

from adaptkin.arms.setup import arm_experiment, load_robot, validate_setup

out = Path("examples_out") / "double_pendulum_height"
out.mkdir(parents=True, exist_ok=True)

# build: nominal arm from example-robot-data, a true arm perturbed by 5 mm per parameter
setup = arm_experiment(
    load_robot("double_pendulum"),
    frame="link2",
    axes="z",
    joints="joint1",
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
