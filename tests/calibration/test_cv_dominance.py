"""The note on a cross-validation whose score rests on a few observations: which ones, their
share, the joints where they lie outside the others' range; how rarely Gaussian errors raise it;
and identify's warning when one posture decides the score."""

from __future__ import annotations

import numpy as np
import pytest

from adaptkin.arms.catalogue import get_robot
from adaptkin.calibration.cv_dominance import DOMINATED, dominance_note, dominant
from adaptkin.calibration.geometric_cross_validation import CrossValidation, folds_of
from adaptkin.calibration.geometric_fit import predict
from adaptkin.calibration.geometric_identification import identify_geometry
from adaptkin.io.logs import MeasurementLog
from adaptkin.model.geometric_model import GeometricModel
from adaptkin.model.geometry_parameters import preset_names
from adaptkin.model.robot import Robot


def scored(squares: np.ndarray, folds: int = 5, kind: str = "interleaved") -> CrossValidation:
    """A cross-validation whose observation ``k`` has squared error ``squares[k]``."""
    held = folds_of(len(squares), folds)
    parts = tuple(squares[h] for h in held)
    rms = float(np.sqrt(np.mean(squares)))
    return CrossValidation(rms, 0, folds, parts, kind, tuple(held))


def test_the_worst_tenth_and_its_share():
    squares = np.ones(20)
    squares[[3, 11]] = [30.0, 20.0]
    rows, worst, share = dominant(scored(squares))
    assert rows.tolist() == [3, 11]  # ceil(20 / 10) = 2, worst first, as log rows
    np.testing.assert_allclose(worst, [30.0, 20.0])
    assert share == pytest.approx(50.0 / 68.0)
    assert dominant(scored(squares, kind="blocked"))[2] == 0.0  # a motion: not judged
    no_rows = CrossValidation(1.0, 0, 5, scored(squares).squares, "interleaved")
    assert dominant(no_rows)[2] == 0.0
    assert dominant(scored(np.zeros(20)))[2] == 0.0


@pytest.mark.parametrize("K", [20, 37, 60, 200, 500])
def test_gaussian_errors_rarely_rest_on_a_few(K):
    # 3-D Gaussian position errors: each observation's squared error is chi-square(3)
    rng = np.random.default_rng(K)
    shares = np.array(
        [dominant(scored(np.sum(rng.normal(size=(K, 3)) ** 2, axis=1)))[2] for _ in range(1000)]
    )
    assert 0.26 < shares.mean() < 0.30  # "about 28 %"
    assert np.sum(shares > DOMINATED) <= 1  # fewer than one in a thousand


def test_the_note_names_the_rows_and_where_they_lie_outside_the_others():
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, (20, 2))
    q[0, 0] = 2.5  # alone on joint a; inside the others' range on joint b
    q[:, 0] = np.clip(q[:, 0], -1.0, 2.5)
    squares = np.full(20, 1e-6)
    squares[0] = 400e-6  # 20 mm
    note = dominance_note(scored(squares), 3.0, q, [("a", 0, "rad"), ("b", 1, "m")])
    assert note is not None
    lo, hi = q[1:, 0].min(), q[1:, 0].max()
    assert f"row 0 (20 mm; a 2.50 rad, the others [{lo:.2f}, {hi:.2f}])" in note
    assert "prior scale 3 rests on 2 of 20 observations" in note
    assert " b " not in note  # inside the others' range: not named
    assert "--prior-log" in note and "adaptkin plan --given" in note
    even = np.full(20, 1e-6)
    assert dominance_note(scored(even), 3.0, q, [("a", 0, "rad")]) is None


@pytest.fixture(scope="module")
def ur5():
    robot = Robot.from_urdf(get_robot("ur5").urdf_path)
    geometry = GeometricModel(robot, "tool0", preset_names(robot, "tool0", "offsets", True, True))
    rng = np.random.default_rng(5)
    theta = rng.normal(0.0, 2e-3, geometry.size)
    q = rng.uniform(-np.pi, np.pi, (40, robot.model.nq))
    x, _, _ = predict(geometry, theta, q)
    return robot, q, x + rng.normal(0.0, 1e-4, x.shape)


def log_of(robot: Robot, q: np.ndarray, x: np.ndarray) -> MeasurementLog:
    joints = tuple(robot.one_dof_joint_names)
    return MeasurementLog(t=np.arange(len(q), dtype=float), joints=joints, q=q,
                          axes=("x", "y", "z"), x=x)  # fmt: skip


def test_identify_warns_when_one_posture_decides_the_score(ur5):
    robot, q, x = ur5
    plain = identify_geometry(robot, "tool0", log_of(robot, q, x), "offsets", compare=False)
    assert not any("rests on" in w for w in plain.warnings)
    bad = x.copy()
    bad[17] += [0.02, 0.0, 0.0]  # one posture 20 mm off
    ident = identify_geometry(robot, "tool0", log_of(robot, q, bad), "offsets", compare=False)
    note = next(w for w in ident.warnings if "rests on" in w)
    assert "rests on 4 of 40 observations" in note and "row 17 (" in note
