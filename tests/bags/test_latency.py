"""The latency of the simulated bags recovered within 1 ms, and a calibration from the bag as
good as from the perfectly aligned CSV log of the same tracker samples."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from adaptkin.calibration.latency import align_recording, estimate_latency
from adaptkin.calibration.log_identification import identify_from_log
from adaptkin.calibration.log_validation import validate_on_log
from adaptkin.exceptions import NotIdentifiable
from adaptkin.io.alignment import timed_streams
from adaptkin.io.logs import MeasurementLog
from adaptkin.io.rosbag import read_bag
from adaptkin.model.parameters import ParameterSet
from adaptkin.model.robot import Robot
from adaptkin.model.task import Task
from adaptkin.sim.simulated_bag import SimulatedRecording, simulate_recording, write_bag
from adaptkin.sim.simulated_log import SensorModel, excitation, jittered_times, simulate_log
from bags.bag_cases import DROPPED, FORMATS, JOINTS, LATENCY, Q0


def streams_of(bags: dict, storage: str, robot: Robot):
    child = FORMATS[storage][1]
    bag = read_bag(bags[storage], "/joint_states", "/tracker/pose", "position", child, robot)
    return timed_streams(bag, robot)


@pytest.mark.parametrize("storage", list(FORMATS))
def test_the_latency_is_recovered_within_a_millisecond(
    storage: str, bags: dict, ur5: Robot
) -> None:
    estimate = estimate_latency(ur5, "tool0", streams_of(bags, storage, ur5))
    assert abs(estimate.latency - LATENCY) < 1e-3
    # the stated uncertainty is small and covers the error
    assert estimate.std < 1e-3
    assert abs(estimate.latency - LATENCY) < 5 * estimate.std + 1e-5
    # the search tried the whole range, and the curve is least near the estimate
    assert estimate.delays.min() <= -0.5 + 1e-9 and estimate.delays.max() >= 0.5 - 1e-9
    assert abs(estimate.delays[np.argmin(estimate.costs)] - estimate.latency) < 1e-3


def test_measurements_in_the_dropped_stretch_are_dropped_and_counted(
    bags: dict, ur5: Robot, recording: SimulatedRecording
) -> None:
    streams = streams_of(bags, "mcap", ur5)
    assert len(streams.joint_quality.gaps) == 1
    start, end = streams.joint_quality.gaps[0]
    assert start < DROPPED[0] < DROPPED[1] < end
    log, alignment = align_recording(ur5, "tool0", streams)
    true_times = recording.tracker_times - LATENCY
    in_gap = int(np.sum((true_times > start) & (true_times < end)))
    assert in_gap > 0
    assert alignment.dropped_in_gaps == in_gap
    assert alignment.used + alignment.dropped_in_gaps + alignment.dropped_outside == len(true_times)
    assert len(log) == alignment.used and log.joints == tuple(JOINTS)
    assert not np.any((log.t > start) & (log.t < end))


def test_a_fixed_latency_is_applied_as_given(
    bags: dict, ur5: Robot, recording: SimulatedRecording
) -> None:
    log, alignment = align_recording(ur5, "tool0", streams_of(bags, "ros1", ur5), latency=0.05)
    assert alignment.latency == 0.05 and alignment.latency_source == "fixed"
    assert np.isnan(alignment.latency_std)
    # log time = tracker stamp - latency, on the joint clock (whose first stamp is 0 here)
    stamps = recording.tracker_times[alignment.kept]
    assert np.allclose(log.t, stamps - 0.05, rtol=0, atol=1e-8)
    # the joints there: the excitation at those times (cubic interpolation of 200 Hz samples)
    expected = excitation(stamps - 0.05, np.array(Q0), 0.8, seed=5)
    assert np.allclose(log.q, expected, rtol=0, atol=1e-6)


def held_out_log(true_robot: Robot, task: Task):
    times = jittered_times(10.0, 50.0, seed=11)
    q = excitation(times, np.array(Q0), 0.8, seed=11)
    return simulate_log(true_robot, task, times, q, SensorModel(0.0, 0.0, 0), seed=12)


def test_a_calibration_from_the_bag_is_as_good_as_from_the_aligned_csv(
    bags: dict,
    ur5: Robot,
    true_ur5: Robot,
    ur5_task: Task,
    ur5_parameters: ParameterSet,
    recording: SimulatedRecording,
) -> None:
    log, alignment = align_recording(ur5, "tool0", streams_of(bags, "mcap", ur5))
    held_out = held_out_log(true_ur5, ur5_task)
    aligned = recording.aligned
    same = MeasurementLog(aligned.t[alignment.kept], aligned.joints, aligned.q[alignment.kept],
                          aligned.axes, aligned.x[alignment.kept])  # fmt: skip
    rms = {}
    for name, data in (("bag", log), ("csv", same), ("csv_all", aligned)):
        ident = identify_from_log(ur5, ur5_parameters, ur5_task, data)
        models = {"nominal": ur5_parameters.nominal, "calibrated": ident.calibrated}
        validation = validate_on_log(ur5, ur5_parameters, ur5_task, models, held_out)
        rms[name] = validation["calibrated"]["rms"]
        rms["nominal"] = validation["nominal"]["rms"]
    assert rms["csv"] < 0.01 * rms["nominal"]  # the calibration works at all
    # as good as the perfectly aligned CSV of the same tracker samples
    assert rms["bag"] <= 1.1 * rms["csv"], rms
    # and as the aligned CSV that also has the samples in the joint-state gap
    assert rms["bag"] <= 1.2 * rms["csv_all"], rms


def test_an_unaligned_bag_calibrates_badly(
    bags: dict, ur5: Robot, true_ur5: Robot, ur5_task: Task, ur5_parameters: ParameterSet
) -> None:
    """The check above can fail: ignoring the 37 ms latency ruins the calibration."""
    held_out = held_out_log(true_ur5, ur5_task)
    log, _ = align_recording(ur5, "tool0", streams_of(bags, "mcap", ur5), latency=0.0)
    ident = identify_from_log(ur5, ur5_parameters, ur5_task, log)
    models = {"calibrated": ident.calibrated}
    assert (
        validate_on_log(ur5, ur5_parameters, ur5_task, models, held_out)["calibrated"]["rms"] > 1e-3
    )


def test_a_latency_beyond_the_search_range_is_not_returned(
    tmp_path: Path, recording: SimulatedRecording, ur5: Robot
) -> None:
    late = replace(recording, tracker_times=recording.tracker_times + 0.3)  # 337 ms late
    path = write_bag(tmp_path / "late", late, "mcap", "point")
    streams = timed_streams(read_bag(path, "/joint_states", "/tracker/pose", robot=ur5), ur5)
    with pytest.raises(NotIdentifiable, match=r"edge of the search range \+-0\.2 s"):
        estimate_latency(ur5, "tool0", streams, max_latency=0.2)
    assert abs(estimate_latency(ur5, "tool0", streams).latency - 0.337) < 1e-3


def test_an_arm_that_does_not_move_does_not_determine_the_latency(
    tmp_path: Path, true_ur5: Robot, ur5_task: Task, ur5: Robot
) -> None:
    still = simulate_recording(true_ur5, ur5_task, Q0, 0.0, duration=4.0, dropped=None)
    path = write_bag(tmp_path / "still", still, "mcap", "point")
    streams = timed_streams(read_bag(path, "/joint_states", "/tracker/pose", robot=ur5), ur5)
    with pytest.raises(NotIdentifiable, match="latency"):
        estimate_latency(ur5, "tool0", streams, max_latency=0.2)
