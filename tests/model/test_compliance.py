"""Gravity compliances of the full model (``<joint>.compliance``): the deflected configuration
against Pinocchio's gravity torques, the theta-Jacobian against finite differences (revolute
and continuous joints), and which patterns select them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.exceptions import InvalidArgument
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names, select_parameters
from adaptkin.model.robot import Robot

TILTED = Path(__file__).parents[1] / "data" / "test_tilted_prismatic.urdf"

LINK = """<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>
<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"""

#: A three-joint arm whose middle joint is continuous (two configuration slots, cos and sin).
CONTINUOUS = f"""<robot name="continuous_arm">
<link name="base"/>
{LINK.format(name="upper", com="0.2 0 0", mass=2.0)}
{LINK.format(name="fore", com="0.15 0 0", mass=1.5)}
{LINK.format(name="hand", com="0.05 0 0", mass=0.5)}
<link name="tool"/>
<joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
<origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
</joint>
<joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
<origin xyz="0.4 0 0" rpy="0.1 0 0"/><axis xyz="0 1 0"/></joint>
<joint name="wrist" type="revolute"><parent link="fore"/><child link="hand"/>
<origin xyz="0.3 0 0"/><axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
</joint>
<joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/>
<origin xyz="0.1 0.02 0"/></joint>
</robot>
"""


def continuous_arm(tmp_path: Path) -> Robot:
    path = tmp_path / "continuous_arm.urdf"
    path.write_text(CONTINUOUS)
    return Robot.from_urdf(path)


def configurations(model: pin.Model, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        q = pin.neutral(model)
        for joint in model.joints[1:]:
            angle = rng.uniform(-2.5, 2.5)
            if joint.nq == 1:
                q[joint.idx_q] = angle
            else:
                q[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        out.append(q)
    return np.array(out)


def models(tmp_path: Path):
    ur5 = Robot.from_urdf(get_robot("ur5").urdf_path)
    base = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([1.0, 0.5, -0.2]))
    for robot, frame in ((ur5, "tool0"), (continuous_arm(tmp_path), "tool")):
        names = preset_names(robot, frame, "full", base=True, marker=True, compliance=True)
        yield GeometricModel(robot, frame, names, base=base, marker=[0.01, -0.02, 0.05])


def test_the_model_is_the_geometric_one_at_the_deflected_configuration(tmp_path):
    """x(q; theta) = x_geom(q + c tau_g(q)), the torques from Pinocchio on the nominal model
    directly, the deflection applied by hand (a continuous joint's cos and sin turned), the
    geometric model (compliances left out) evaluated there."""
    for geometry in models(tmp_path):
        rng = np.random.default_rng(5)
        theta = rng.normal(0.0, 0.01, geometry.size)
        columns = [k for k, _ in geometry.compliances]
        theta[columns] = rng.normal(0.0, 2e-3, len(columns))
        model = geometry.robot.model
        data = model.createData()
        q = configurations(model, 20, 6)
        x, R, _ = geometry.linearize(theta).evaluate_many(q)
        geometric = GeometricModel(
            geometry.robot, geometry.frame,
            [n for n in geometry.names if not n.endswith(".compliance")],
            base=geometry.base, marker=geometry.marker,
        )  # fmt: skip
        keep = [k for k, n in enumerate(geometry.names) if not n.endswith(".compliance")]
        largest = 0.0
        for k, qk in enumerate(q):
            tau = pin.computeGeneralizedGravity(model, data, qk)
            bent = qk.copy()
            for column, joint_id in geometry.compliances:
                joint = model.joints[joint_id]
                angle = theta[column] * tau[joint.idx_v]
                largest = max(largest, abs(tau[joint.idx_v]))
                if joint.nq == 1:
                    bent[joint.idx_q] += angle
                else:
                    c, s = np.cos(angle), np.sin(angle)
                    cq, sq = qk[joint.idx_q : joint.idx_q + 2]
                    bent[joint.idx_q : joint.idx_q + 2] = c * cq - s * sq, s * cq + c * sq
            x_ref, R_ref = geometric.measure(bent, theta[keep])
            np.testing.assert_allclose(x[k], x_ref, atol=1e-12)
            np.testing.assert_allclose(R[k], R_ref, atol=1e-12)
        assert largest > 1.0  # [Nm]: the deflections are real


def test_theta_jacobian_with_compliances_equals_finite_differences(tmp_path):
    for geometry in models(tmp_path):
        rng = np.random.default_rng(7)
        columns = [k for k, _ in geometry.compliances]
        q = configurations(geometry.robot.model, 5, 8)
        for compliance in (0.0, 2e-3):
            theta = rng.normal(0.0, 0.01, geometry.size)
            theta[columns] = rng.normal(0.0, compliance, len(columns))
            _, _, Y = geometry.linearize(theta).evaluate_many(q)
            h = 1e-7
            for k in range(geometry.size):
                step = np.zeros(geometry.size)
                step[k] = h
                xp, Rp, _ = geometry.linearize(theta + step).evaluate_many(q)
                xm, Rm, _ = geometry.linearize(theta - step).evaluate_many(q)
                fd_x = (xp - xm) / (2 * h)
                fd_R = np.array([pin.log3(a @ b.T) for a, b in zip(Rp, Rm, strict=True)]) / (2 * h)
                np.testing.assert_allclose(Y[:, :3, k], fd_x, atol=1e-6 * max(1, abs(fd_x).max()))
                np.testing.assert_allclose(Y[:, 3:, k], fd_R, atol=1e-6 * max(1, abs(fd_R).max()))
            one = geometry.linearize(theta).evaluate(q[0])
            np.testing.assert_allclose(one.Y, Y[0], atol=1e-12)
            assert np.abs(Y[:, :, columns]).max() > 1.0  # m per rad/Nm: the columns are not empty


def test_q_jacobian_with_compliances_equals_finite_differences(tmp_path):
    """``J = dx/dq`` with respect to the measured joints, through the deflection ``q' = q + C
    tau_g(q)``: the control law's Jacobian (``J(q') (I + C dtau_g/dq)``)."""
    for geometry in models(tmp_path):
        rng = np.random.default_rng(9)
        theta = rng.normal(0.0, 0.01, geometry.size)
        columns = [k for k, _ in geometry.compliances]
        theta[columns] = rng.normal(0.0, 5e-3, len(columns))
        lin = geometry.linearize(theta)
        model, h = geometry.robot.model, 1e-7
        largest = 0.0
        for q in configurations(model, 5, 10):
            one = lin.evaluate(q)
            rigid = lin.pinocchio_pass(lin.deflected(q.reshape(1, -1))[0][0])[0]
            for k in range(model.nv):
                dq = np.zeros(model.nv)
                dq[k] = h
                p, m = (
                    lin.evaluate(pin.integrate(model, q, dq)),
                    lin.evaluate(pin.integrate(model, q, -dq)),
                )
                fd_x = (p.x - m.x) / (2 * h)
                fd_R = pin.log3(p.R @ m.R.T) / (2 * h)
                np.testing.assert_allclose(one.J[:3, k], fd_x, atol=1e-6 * max(1, abs(fd_x).max()))
                np.testing.assert_allclose(one.J[3:, k], fd_R, atol=1e-6 * max(1, abs(fd_R).max()))
            # the deflection's own part is not round-off: J(q') alone differs
            largest = max(
                largest, float(np.abs(one.J[3:] - geometry.base.rotation @ rigid[3:]).max())
            )
        assert largest > 1e-3


def test_the_online_pass_evaluates_the_model_with_a_continuous_joint(tmp_path):
    """The online step's pass (``step_pass``, its compiled deflection turning a continuous
    joint's ``(cos, sin)``) gives the controller the point, regressor and Jacobian that
    ``evaluate`` gives."""
    from adaptkin.control.geometric_controller import GeometricController
    from adaptkin.model.task import Task

    geometry = list(models(tmp_path))[1]
    assert any(j.nq == 2 for j in geometry.robot.model.joints[1:])
    rng = np.random.default_rng(11)
    theta = rng.normal(0.0, 0.01, geometry.size)
    theta[[k for k, _ in geometry.compliances]] = 5e-3
    robot = geometry.robot
    task = Task.create(robot, geometry.frame, "x,y,z", robot.one_dof_joint_names, square=False)
    ctl = GeometricController(geometry, task, theta_initial=theta)
    lin = geometry.linearize(theta)
    for k, q in enumerate(configurations(robot.model, 3, 12)):
        ctl.step(0.01 * k, q, None, np.zeros(3), np.zeros(3))
        expected = lin.evaluate(q)
        np.testing.assert_allclose(ctl.arrays.Jq, expected.J, atol=1e-12)
        np.testing.assert_allclose(ctl.arrays.x, expected.x, atol=1e-13)
        np.testing.assert_allclose(ctl.arrays.Y6, expected.Y, atol=1e-12)


def test_patterns_select_compliances_only_by_name():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    names = [p.name for p in select_parameters(robot, "tool0", "shoulder_lift_joint.*")]
    assert "shoulder_lift_joint.compliance" not in names and len(names) == 7
    chosen = [p.name for p in select_parameters(robot, "tool0", "*.compliance")]
    assert chosen == [f"{j}.compliance" for j in (
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
        "wrist_2_joint", "wrist_3_joint")]  # fmt: skip
    assert "elbow_joint.compliance" not in preset_names(robot, "tool0", "full", True, True)
    assert "elbow_joint.compliance" in preset_names(robot, "tool0", "full", compliance=True)
    units = {p.unit for p in select_parameters(robot, "tool0", "*.compliance")}
    assert units == {"rad/Nm"}


def test_a_prismatic_or_massless_joint_has_no_compliance_and_says_so(tmp_path):
    tilted = Robot.from_urdf(TILTED)
    prismatic = next(
        j for j in tilted.model.names[1:]
        if tilted.model.joints[tilted.model.getJointId(j)].shortname().startswith("JointModelP")
    )  # fmt: skip
    with pytest.raises(InvalidArgument, match="not revolute, it has no compliance"):
        select_parameters(tilted, "tool", f"{prismatic}.compliance")
    revolute = next(p.owner for p in select_parameters(tilted, "tool", "*.compliance"))
    with pytest.raises(InvalidArgument, match="no mass.*<inertial>"):
        GeometricModel(tilted, "tool", [f"{revolute}.compliance"])
