"""Device samples: cheap to build, equal to the hal types built the ordinary way; a velocity
to motors turned off is warned about once."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from structlog.testing import capture_logs

from pshal.hal.interfaces.laser import LaserData
from pshal.sim_backend.devices import trusted_laser_data


def frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def test_trusted_laser_data_equals_an_ordinary_laser_data() -> None:
    ranges = frozen(np.linspace(0.5, 8.0, 2 * 180, dtype=np.float32).reshape(2, 180))
    intensity = frozen(np.zeros((2, 180), np.uint8))
    fast = trusted_laser_data(1.5, -1.5, 1.5, 3.0 / 179, 8.0, ranges[1], intensity[1], 42)
    slow = LaserData(1.5, -1.5, 1.5, 3.0 / 179, 8.0, ranges[1], intensity[1], 42)
    assert fast == slow
    assert type(fast) is LaserData
    assert fast.id == 42 and fast.timestamp == 1.5
    np.testing.assert_array_equal(fast.bearings, slow.bearings)


def test_trusted_laser_data_shares_the_read_only_row() -> None:
    ranges = frozen(np.ones((2, 4), np.float32))
    intensity = frozen(np.zeros((2, 4), np.uint8))
    sample = trusted_laser_data(0.0, -1.0, 1.0, 2.0 / 3, 8.0, ranges[0], intensity[0], 1)
    assert np.shares_memory(sample.ranges, ranges)
    with pytest.raises(ValueError):
        sample.ranges[0] = 0.0


def test_writable_arrays_fall_back_to_laser_datas_own_copy() -> None:
    ranges = np.ones(4, np.float32)
    sample = trusted_laser_data(0.0, -1.0, 1.0, 2.0 / 3, 8.0, ranges, np.zeros(4, np.uint8), 1)
    ranges[0] = 5.0
    assert sample.ranges[0] == 1.0
    assert not sample.ranges.flags.writeable


def test_mismatched_intensity_is_still_refused() -> None:
    with pytest.raises(ValueError, match="intensities"):
        trusted_laser_data(0.0, -1.0, 1.0, 0.5, 8.0, frozen(np.ones(5, np.float32)),
                           frozen(np.zeros(3, np.uint8)), 1)


def test_position_sample_is_rebuilt_after_set_odometry_within_a_tick(sim) -> None:
    from pshal.hal.geometry import Pose2d

    pos = sim().robots[0].position2d()
    first = pos.latest()
    assert pos.latest() is first
    pos.set_odometry(Pose2d(1.0, 2.0, 0.5))
    second = pos.latest()
    assert second is not first and second.pose == Pose2d(1.0, 2.0, 0.5)
    assert second.timestamp == first.timestamp


@pytest.mark.parametrize("cls, args", [
    ("Pose2d", (1.0, -2.0, 0.5)),
    ("Velocity2d", (0.3, 0.0, -0.1)),
    ("GroundTruthData", (0.2, "pose")),
    ("Position2dData", (0.2, "pose", "velocity", True)),
    ("BlobfinderData", (0.3, 80, 60, ())),
    ("FiducialData", (0.4, ())),
])
def test_slot_builder_builds_the_same_object_as_the_constructor(cls: str, args: tuple) -> None:
    from pshal.hal import geometry, interfaces
    from pshal.hal.geometry import Pose2d, Velocity2d
    from pshal.sim_backend.devices import slot_builder

    target = getattr(geometry, cls, None) or getattr(interfaces, cls)
    values = tuple(Pose2d(1, 2, 3) if a == "pose" else Velocity2d(1, 0, 2) if a == "velocity"
                   else a for a in args)
    build = slot_builder(target)
    assert build is not target  # the fast path applies to every sample type we build
    fast, slow = build(*values), target(*values)
    assert type(fast) is target and fast == slow and repr(fast) == repr(slow)
    assert hash(fast) == hash(slow)


def test_slot_builder_keeps_the_constructor_of_a_class_with_checks() -> None:
    from pshal.sim_backend.devices import slot_builder

    assert slot_builder(LaserData) is LaserData
    assert slot_builder(int) is int


def test_a_robot_standing_still_keeps_its_pose_object_and_gets_fresh_samples(sim) -> None:
    backend = sim(robots=[{"name": "r0", "pose": [1.0, 0.5, 30]}])
    pos = backend.robots[0].position2d()
    backend.step()
    first = pos.latest()
    backend.step()  # no command: the robot stays where it is
    second = pos.latest()
    assert second is not first and second.timestamp > first.timestamp
    assert second.pose == first.pose
    assert second.pose is first.pose  # equal numbers (none zero): the same immutable Pose2d
    pos.set_cmd_vel(0.3, 0.0)
    backend.step()
    third = pos.latest()
    assert third.pose.x > second.pose.x and third.pose is not second.pose


def test_a_pose_with_a_zero_coordinate_is_built_anew_each_tick(sim) -> None:
    # 0.0 == -0.0: equal numbers are only the same bits when none is zero.
    backend = sim()  # r0 at (0, 0, 0)
    pos = backend.robots[0].position2d()
    backend.step()
    first = pos.latest()
    backend.step()
    assert pos.latest().pose == first.pose and pos.latest().pose is not first.pose


UNPOWERED = "velocity commanded while the motors are off"


@pytest.fixture
def position() -> Any:
    from pshal.sim_backend.world import SimBackend

    return SimBackend.from_file(None, seed=0).robots[1].position2d()


def unpowered_warnings(logs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [e for e in logs if e["log_level"] == "warning" and UNPOWERED in e["event"]]


def test_motors_are_on_from_the_start_so_velocities_do_not_warn(position: Any) -> None:
    with capture_logs() as logs:
        position.set_cmd_vel(0.3, 0.1)
    assert unpowered_warnings(logs) == []


def test_a_velocity_to_motors_turned_off_logs_one_warning_naming_the_robot(
        position: Any) -> None:
    with capture_logs() as logs:
        position.set_motor_power(False)
        for _ in range(5):
            position.set_cmd_vel(0.3, -0.2)
        position.set_motor_power(True)
    (warning,) = unpowered_warnings(logs)
    assert (warning["robot"], warning["address"], warning["vx"], warning["va"]) == (
        "r1", "position2d:0", 0.3, -0.2)


def test_a_zero_velocity_to_motors_turned_off_does_not_warn(position: Any) -> None:
    with capture_logs() as logs:
        position.set_motor_power(False)
        position.set_cmd_vel(0.0, 0.0)
        position.set_motor_power(True)
    assert unpowered_warnings(logs) == []


def test_each_powered_off_period_warns_once(position: Any) -> None:
    with capture_logs() as logs:
        position.set_motor_power(False)
        position.set_cmd_vel(0.3, 0.0)
        position.set_motor_power(False)     # still the same period
        position.set_cmd_vel(0.3, 0.0)
        position.set_motor_power(True)
        position.set_cmd_vel(0.3, 0.0)
        position.set_motor_power(False)     # a new period
        position.set_cmd_vel(0.0, 0.3)
        position.set_motor_power(True)
    assert [e["va"] for e in unpowered_warnings(logs)] == [0.0, 0.3]
