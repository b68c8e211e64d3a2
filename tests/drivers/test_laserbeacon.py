"""Laser beacons → fiducial, over synthetic scans and over the SICK driver and its fake."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest

from pshal.drivers.laserbeacon import LaserBeaconFiducial, find_beacons
from pshal.drivers.sicklms200.fake import FakeSickLms200
from pshal.hal import registry
from pshal.hal.clock import WallClock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import ConfigError
from pshal.hal.geometry import Pose2d, Velocity2d
from pshal.hal.hardware import build_robot
from pshal.hal.interfaces.laser import LaserData
from pshal.hal.interfaces.position2d import Position2dData

RES = math.radians(0.5)
N = 361  # 180° at 0.5°: beam 180 looks straight ahead


def scan(reflectors: list[tuple[int, int, float]], background_m: float = 5.0, scan_id: int = 1,
         timestamp: float = 1.0, level: int = 1) -> LaserData:
    """A scan with ``background_m`` everywhere and, per (first, last, range) reflector,
    beams first..last at that range with intensity ``level``."""
    ranges = np.full(N, background_m)
    intensity = np.zeros(N, np.uint8)
    for first, last, r in reflectors:
        ranges[first:last + 1] = r
        intensity[first:last + 1] = level
    return LaserData(timestamp, -math.pi / 2, math.pi / 2, RES, 8.0, ranges, intensity, scan_id)


class StubLaser:
    address = "laser:0"

    def __init__(self, data: LaserData | None = None, pose: Pose2d | None = None) -> None:
        self.data = data
        self._pose = pose or Pose2d()
        self.reads = 0

    def latest(self) -> LaserData | None:
        self.reads += 1
        return self.data

    def pose(self) -> Pose2d:
        return self._pose


class StubOdometry:
    address = "position2d:0"

    def __init__(self, pose: Pose2d) -> None:
        self.pose = pose

    def latest(self) -> Position2dData:
        return Position2dData(0.0, self.pose, Velocity2d(), False)


def finder(devices: dict[str, Any], **options: Any) -> LaserBeaconFiducial:
    node = ConfigNode({"driver": "laserbeacon", **options}, "robot.yaml",
                      ("devices", "fiducial:0"))
    return LaserBeaconFiducial("fiducial:0", node, devices, WallClock())


def chord(r: float, beams: int) -> float:
    return 2 * r * math.sin((beams - 1) * RES / 2)


# -- clustering ----------------------------------------------------------------------------------

def test_registry_name_laserbeacon_loads_this_driver() -> None:
    assert registry.load("laserbeacon") is LaserBeaconFiducial


def test_a_reflector_straight_ahead_is_one_beacon_at_its_centre() -> None:
    (b,) = find_beacons(scan([(178, 182, 2.0)]))
    assert b.bearing_rad == pytest.approx(0.0, abs=1e-9)
    assert b.range_m == pytest.approx(np.mean(2.0 * np.cos((np.arange(5) - 2) * RES)))
    assert b.beams == 5


def test_beacon_width_is_the_chord_between_its_extreme_points() -> None:
    (b,) = find_beacons(scan([(100, 108, 3.0)]))
    assert b.width_m == pytest.approx(chord(3.0, 9))


def test_separate_reflectors_are_separate_beacons_in_beam_order() -> None:
    beacons = find_beacons(scan([(40, 43, 2.0), (300, 302, 4.0)]))
    assert [round(b.range_m) for b in beacons] == [2, 4]
    assert beacons[0].bearing_rad < 0 < beacons[1].bearing_rad


def test_a_range_jump_splits_adjacent_reflective_beams() -> None:
    beacons = find_beacons(scan([(100, 104, 2.0), (105, 109, 3.0)]), max_gap_m=0.2)
    assert len(beacons) == 2


def test_intensity_below_the_threshold_is_not_a_beacon() -> None:
    assert find_beacons(scan([(100, 104, 2.0)], level=1), threshold=2) == []


def test_beams_without_a_return_are_never_beacons() -> None:
    assert find_beacons(scan([(100, 104, 8.0)])) == []


def test_min_beams_drops_single_glints() -> None:
    assert find_beacons(scan([(100, 100, 2.0)]), min_beams=2) == []


def test_a_laser_without_intensities_sees_no_beacons() -> None:
    s = LaserData(0.0, -1.0, 1.0, 0.1, 8.0, np.ones(21), np.zeros(0, np.uint8), 1)
    assert find_beacons(s) == []


# -- identity ------------------------------------------------------------------------------------

WIDTHS = [{"id": 1, "width": 0.15}, {"id": 2, "width": 0.30}]


def beacon_of_width(width: float, r: float = 2.0, centre: int = 180) -> list[tuple[int, int,
                                                                                   float]]:
    beams = round(2 * math.asin(width / 2 / r) / RES) + 1
    return [(centre - beams // 2, centre - beams // 2 + beams - 1, r)]


def test_beacons_are_identified_by_the_nearest_configured_width() -> None:
    laser = StubLaser(scan(beacon_of_width(0.30, centre=100) + beacon_of_width(0.15, centre=260)))
    data = finder({"laser:0": laser}, beacons=WIDTHS).latest()
    assert data is not None and [i.id for i in data.items] == [2, 1]


def test_a_width_matching_no_beacon_is_unidentified() -> None:
    laser = StubLaser(scan(beacon_of_width(0.6)))
    data = finder({"laser:0": laser}, beacons=WIDTHS).latest()
    assert data is not None and [i.id for i in data.items] == [-1]


def test_without_configured_beacons_every_beacon_is_unidentified() -> None:
    data = finder({"laser:0": StubLaser(scan([(178, 182, 2.0)]))}).latest()
    assert data is not None and [i.id for i in data.items] == [-1]


def test_fiducial_pose_is_the_beacon_centre_in_the_sensor_frame() -> None:
    laser = StubLaser(scan([(178, 182, 2.0)]))
    (item,) = finder({"laser:0": laser}).latest().items  # type: ignore[union-attr]
    assert (item.range, item.bearing) == pytest.approx((1.9996, 0.0), abs=1e-3)


def test_beacons_at_known_places_are_identified_from_the_robots_pose() -> None:
    # Robot at (1, 1) facing +y; laser mounted 0.1 m ahead; beacon 2 m straight ahead.
    laser = StubLaser(scan([(179, 181, 2.0)]), pose=Pose2d(0.1, 0.0, 0.0))
    odom = StubOdometry(Pose2d(1.0, 1.0, math.pi / 2))
    known = [{"id": 7, "x": 1.0, "y": 3.1}, {"id": 8, "x": 3.0, "y": 1.0}]
    data = finder({"laser:0": laser, "position2d:0": odom}, beacons=known,
                  pose="position2d:0").latest()
    assert data is not None and [i.id for i in data.items] == [7]


def test_known_places_need_a_pose_source() -> None:
    with pytest.raises(ConfigError, match="pose"):
        finder({"laser:0": StubLaser()}, beacons=[{"id": 1, "x": 0.0, "y": 0.0}])


# -- laziness ------------------------------------------------------------------------------------

def test_nothing_before_the_first_scan() -> None:
    assert finder({"laser:0": StubLaser(None)}).latest() is None


def test_the_same_scan_is_not_processed_twice() -> None:
    laser = StubLaser(scan([(178, 182, 2.0)]))
    f = finder({"laser:0": laser})
    assert f.latest() is f.latest()


def test_a_new_scan_gives_new_fiducials_stamped_with_its_time() -> None:
    laser = StubLaser(scan([(178, 182, 2.0)], scan_id=1, timestamp=1.0))
    f = finder({"laser:0": laser})
    f.latest()
    laser.data = scan([(178, 182, 2.0), (20, 24, 1.0)], scan_id=2, timestamp=1.1)
    data = f.latest()
    assert data is not None and (data.timestamp, len(data.items)) == (1.1, 2)


# -- configuration -------------------------------------------------------------------------------

def test_a_missing_laser_is_a_config_error_naming_the_key_and_the_address() -> None:
    with pytest.raises(ConfigError, match=r"fiducial:0\.laser.*laser:1"):
        finder({"laser:0": StubLaser()}, laser="laser:1")


def test_unknown_option_is_rejected() -> None:
    with pytest.raises(ConfigError, match="treshold"):
        finder({"laser:0": StubLaser()}, treshold=2)


def test_a_beacon_entry_needs_a_width_or_a_place() -> None:
    with pytest.raises(ConfigError, match=r"beacons\[0\]"):
        finder({"laser:0": StubLaser()}, beacons=[{"id": 1}])


# -- over a real driver --------------------------------------------------------------------------

def _laser_and_finder(port: str) -> ConfigNode:
    """A robot file's node: an LMS200 on ``port`` and the beacon finder over it."""
    return ConfigNode({
        "name": "p1",
        "devices": {
            "laser:0": {"driver": "sicklms200", "port": port, "settle_s": 0.0,
                        "timeout_s": 0.3},
            "fiducial:0": {"driver": "laserbeacon", "laser": "laser:0",
                           "beacons": [{"id": 4, "width": 0.15}]},
        },
    }, "pioneer.yaml")


def test_finds_the_fake_lms_reflector_through_a_robot_file() -> None:
    with FakeSickLms200(rate_hz=25) as lms:
        robot_node = _laser_and_finder(lms.url)
        robot, drivers = build_robot(robot_node, WallClock())
        for d in drivers:
            d.configure()
        for d in drivers:
            d.activate()
        try:
            deadline = time.monotonic() + 3.0
            data = None
            while time.monotonic() < deadline:
                data = robot.fiducial().latest()
                if data is not None and data.items:
                    break
                time.sleep(0.02)
        finally:
            for d in reversed(drivers):
                d.deactivate()
                d.close()
    assert data is not None
    item = data.items[0]
    assert item.range == pytest.approx(3.0, abs=0.01)
    assert item.id == 4


def test_every_driver_of_a_robot_file_reads_its_reconnects_the_beacon_finder_zero() -> None:
    with FakeSickLms200(rate_hz=25) as lms:
        robot_node = _laser_and_finder(lms.url)
        _, drivers = build_robot(robot_node, WallClock())
    for d in drivers:
        assert d.reconnects == 0
        assert d.counts()["reconnects"] == 0 and d.counts()["failed_reconnects"] == 0
