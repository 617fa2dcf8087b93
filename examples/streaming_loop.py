"""Your own control loop: `AdaptiveController.step` once per sample, a `LogWriter` keeping the log.

Run: `python examples/streaming_loop.py [SECONDS]` (default 10 s)
Writes session.csv and estimator.npz into the current folder; prints the held-out error.

The loop between the `# --- loop` markers is the one docs/calibrating-a-physical-arm.md shows
(`tests/docs/test_doc_snippets.py` holds the page to it). Here a simulated UR10 stands behind
`robot_clock`, `read_encoders`, `read_tracker` and `send_velocity`: 3-D position of `tool0` on its
first three joints, a true arm 5 mm off per parameter, 0.1 mm tracker noise, 200 Hz, one sample in
twenty lost.
"""

import sys

import numpy as np
import pinocchio as pin

from adaptkin import AdaptiveController, ControllerSettings, Robot
from adaptkin.arms.setup import arm_experiment, validate_setup
from adaptkin.io.logs import LogWriter

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
setup = arm_experiment(Robot.from_catalogue("ur10"), axes="x,y,z", duration=duration, seed=0)
robot, parameters, task, trajectory = setup.nominal, setup.parameters, setup.task, setup.trajectory

# the simulated arm behind the loop's four functions
rate, rng = 200.0, np.random.default_rng(0)
true_model = setup.true_robot.model
true_data = true_model.createData()
state = {"k": 0, "q": task.configuration(setup.experiment.q0)}


def robot_clock() -> float:
    return state["k"] / rate


def read_encoders() -> np.ndarray:
    return task.active(state["q"])


def read_tracker() -> np.ndarray | None:
    if rng.uniform() < 0.05:
        return None  # target lost
    pin.forwardKinematics(true_model, true_data, state["q"])
    position = pin.updateFramePlacement(true_model, true_data, task.frame_id).translation
    return position[list(task.rows)] + rng.normal(0.0, 1e-4, size=task.dim)


def send_velocity(tau: np.ndarray) -> None:
    v = np.zeros(true_model.nv)
    v[list(task.v_indices)] = tau
    state["q"] = pin.integrate(true_model, state["q"], v / rate)
    state["k"] += 1


class Running:
    def __bool__(self) -> bool:
        return state["k"] <= duration * rate


running = Running()

# --- loop (the page also shows its imports)
settings = ControllerSettings.for_arms()  # arm settings: information sum, glitch gate on
controller = AdaptiveController(robot, parameters, task, settings)
with LogWriter("session.csv", task.joints, task.axes) as log:  # flushed after every row
    while running:
        t, q = robot_clock(), read_encoders()  # [s], [rad] of the task's joints
        x = read_tracker()  # [m], or None when the target is lost
        xd, xd_dot = trajectory.sample(t)
        tau = controller.step(t, q, x, xd, xd_dot)  # joint-velocity command [rad/s]
        log.append(t, q, x)
        send_velocity(tau)
controller.save("estimator.npz")  # resume later with AdaptiveController.load(...)
# --- loop

for line in validate_setup(setup, controller.phi_hat).lines():
    print(line)
