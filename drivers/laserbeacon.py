"""Laser beacons → fiducial: reflective markers found in a laser's intensity values.

Works over any laser device, real (``sicklms200``) or simulated, built earlier on the same
robot::

    laser:0:    {driver: sicklms200, port: /dev/ttyS1}
    fiducial:0: {driver: laserbeacon, laser: "laser:0", threshold: 1,
                 beacons: [{id: 1, width: 0.15}, {id: 2, width: 0.30}]}

Each time the laser has a new scan (checked lazily in ``latest()``, so it runs in lockstep
simulation as well as against a reader thread), consecutive beams with intensity ≥
``threshold`` and a valid range (0 < r < max_range) form one beacon; a range jump larger than
``max_gap_m`` between neighbours splits it. A beacon's range and bearing are those of the mean
of its points (sensor frame); its width is the chord between its two extreme points (so a
beacon seen with few beams looks slightly narrower than it is).

Identity, per beacon, from the configured ``beacons``:

* ``{id, width}`` — the entry whose width is nearest, within ``width_tolerance_m``;
* ``{id, x, y}`` — a beacon at a known place in the odometry/world frame: the entry nearest to
  where the beacon is seen, within ``position_tolerance_m``. This needs ``pose: "position2d:0"``
  (a device whose ``latest().pose`` is the robot's pose) and uses the laser's mount pose
  (``laser.pose()`` if the laser has one);
* an entry with both must match both. Anything unmatched has id -1.

Options: laser ("laser:0"), threshold (1), max_gap_m (0.2), min_beams (1), beacons ([]),
width_tolerance_m (0.05), position_tolerance_m (0.3), pose (none).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pshal.drivers.link import canonical_addresses
from pshal.hal.clock import Clock
from pshal.hal.config import ConfigNode
from pshal.hal.errors import PshalError
from pshal.hal.geometry import Pose2d
from pshal.hal.hardware import driver_options
from pshal.hal.interfaces.fiducial import FiducialData, FiducialItem
from pshal.hal.interfaces.laser import LaserData
from pshal.hal.robot import format_address, parse_address

OPTIONS: dict[str, Any] = {
    "laser": "laser:0",
    "threshold": 1,
    "max_gap_m": 0.2,
    "min_beams": 1,
    "beacons": [],
    "width_tolerance_m": 0.05,
    "position_tolerance_m": 0.3,
    "pose": None,
}


@dataclass(frozen=True, slots=True)
class Beacon:
    """A reflector seen in one scan, in the sensor frame."""

    range_m: float
    bearing_rad: float
    width_m: float
    beams: int


@dataclass(frozen=True, slots=True)
class KnownBeacon:
    """A configured beacon: its id and its width and/or position (m)."""

    id: int
    width_m: float | None = None
    x: float | None = None
    y: float | None = None

    @property
    def has_position(self) -> bool:
        return self.x is not None and self.y is not None


def find_beacons(scan: LaserData, threshold: int = 1, max_gap_m: float = 0.2,
                 min_beams: int = 1) -> list[Beacon]:
    """Cluster consecutive reflective beams of ``scan`` into beacons."""
    if scan.intensity.size == 0:
        return []
    ranges = scan.ranges.astype(np.float64)
    valid = (scan.intensity >= threshold) & (ranges > 0) & (ranges < scan.max_range)
    if not valid.any():
        return []
    bearings = scan.bearings
    xs, ys = ranges * np.cos(bearings), ranges * np.sin(bearings)
    # A cluster starts at a valid beam whose predecessor is invalid or too far away.
    idx = np.flatnonzero(valid)
    jump = np.abs(np.diff(ranges[idx])) > max_gap_m
    breaks = (np.diff(idx) != 1) | jump
    starts = np.concatenate(([0], np.flatnonzero(breaks) + 1))
    ends = np.concatenate((starts[1:], [idx.size]))
    out: list[Beacon] = []
    for s, e in zip(starts, ends, strict=True):
        members = idx[s:e]
        if members.size < min_beams:
            continue
        cx, cy = float(xs[members].mean()), float(ys[members].mean())
        first, last = members[0], members[-1]
        width = math.hypot(xs[last] - xs[first], ys[last] - ys[first])
        out.append(Beacon(math.hypot(cx, cy), math.atan2(cy, cx), width, int(members.size)))
    return out


def identify(beacon: Beacon, known: Sequence[KnownBeacon], width_tolerance_m: float,
             position_tolerance_m: float, sensor_pose: Pose2d | None) -> int:
    """The id of the known beacon that matches ``beacon`` best, or -1.

    ``sensor_pose`` is the laser's pose in the frame of the known positions (None when there
    is no pose source: entries with a position then never match)."""
    seen: Pose2d | None = None
    if sensor_pose is not None:
        seen = sensor_pose.compose(Pose2d(beacon.range_m * math.cos(beacon.bearing_rad),
                                          beacon.range_m * math.sin(beacon.bearing_rad)))
    best, best_score = -1, math.inf
    for k in known:
        score = 0.0
        if k.width_m is not None:
            d = abs(beacon.width_m - k.width_m)
            if d > width_tolerance_m:
                continue
            score += d / width_tolerance_m
        if k.has_position:
            if seen is None:
                continue
            assert k.x is not None and k.y is not None
            d = math.hypot(seen.x - k.x, seen.y - k.y)
            if d > position_tolerance_m:
                continue
            score += d / position_tolerance_m
        if score < best_score:
            best, best_score = k.id, score
    return best


class LaserBeaconDevice:
    """The ``fiducial`` device, computed from the laser's newest scan on demand."""

    def __init__(self, address: str, finder: LaserBeaconFiducial) -> None:
        self.address = address
        self._finder = finder

    def latest(self) -> FiducialData | None:
        return self._finder.latest()

    @property
    def connected(self) -> bool:
        """The laser's link is up (a laser without ``connected``, e.g. a simulated one, is)."""
        return bool(getattr(self._finder._laser, "connected", True))

    def age_s(self) -> float | None:
        """Seconds since the scan the latest fiducials come from, by the driver's clock."""
        data = self.latest()
        return None if data is None else max(0.0, self._finder.clock.now() - data.timestamp)


class LaserBeaconFiducial:
    """Player's ``laserbar``/``laserbeacon`` role: a fiducial finder over a laser."""

    PROVIDES = ("fiducial",)

    def __init__(self, addresses: Sequence[str] | str, options: ConfigNode,
                 devices: Mapping[str, Any], clock: Clock) -> None:
        driver_options(options, OPTIONS)
        self.addresses = canonical_addresses(addresses, self.PROVIDES, "laserbeacon")
        self.address = self.addresses[0]
        self.clock = clock
        laser_address = options.string("laser", OPTIONS["laser"])
        self._laser = _lookup(options, devices, "laser", laser_address)
        self.threshold = options.integer("threshold", OPTIONS["threshold"], min=1, max=7)
        self.max_gap_m = options.number("max_gap_m", OPTIONS["max_gap_m"], positive=True)
        self.min_beams = options.integer("min_beams", OPTIONS["min_beams"], min=1)
        self.width_tolerance_m = options.number(
            "width_tolerance_m", OPTIONS["width_tolerance_m"], positive=True)
        self.position_tolerance_m = options.number(
            "position_tolerance_m", OPTIONS["position_tolerance_m"], positive=True)
        self.known = tuple(_known_beacon(node) for node in options.sequence("beacons", []))
        pose_address = options.get("pose")
        self._pose_source: Any = None
        if pose_address is not None:
            self._pose_source = _lookup(options, devices, "pose",
                                        options.string("pose"))
        elif any(k.has_position for k in self.known):
            raise options.error(None, 'a pose source such as "position2d:0" (beacons with x, y '
                                "are identified from the robot's pose)", "pose")
        self.devices = {a: LaserBeaconDevice(a, self) for a in self.addresses}
        self._lock = threading.Lock()
        self._key: tuple[int, float] | None = None
        self._latest: FiducialData | None = None

    # -- the driver contract (nothing to open: the laser's driver owns the port) -----------
    @property
    def device(self) -> LaserBeaconDevice:
        """The primary address's device (the one-device contract, during the switch to
        :attr:`devices`)."""
        return self.devices[self.address]

    def configure(self) -> None:
        pass

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        pass

    def close(self) -> None:
        pass

    def check(self) -> None:
        pass

    def counts(self) -> dict[str, int]:
        """The link counters every driver has; this one has no link of its own (the laser's
        driver counts its drops and reconnects), so they stay zero."""
        return {"disconnects": 0, "reconnects": 0, "failed_reconnects": 0}

    @property
    def reconnects(self) -> int:
        """Always 0: no link of its own (see :meth:`counts`)."""
        return 0

    # -- computing --------------------------------------------------------------------------
    def latest(self) -> FiducialData | None:
        scan = self._laser.latest()
        if scan is None:
            return None
        key = (scan.id, scan.timestamp)
        with self._lock:
            if key == self._key:
                return self._latest
        data = self.detect(scan)
        with self._lock:
            self._key, self._latest = key, data
        return data

    def detect(self, scan: LaserData) -> FiducialData:
        """The fiducials in ``scan`` (pure apart from reading the pose source)."""
        sensor_pose = self._sensor_pose()
        items = tuple(
            FiducialItem.from_polar(
                identify(b, self.known, self.width_tolerance_m, self.position_tolerance_m,
                         sensor_pose),
                b.range_m, b.bearing_rad)
            for b in find_beacons(scan, self.threshold, self.max_gap_m, self.min_beams)
        )
        return FiducialData(timestamp=scan.timestamp, items=items)

    def _sensor_pose(self) -> Pose2d | None:
        if self._pose_source is None:
            return None
        sample = self._pose_source.latest()
        if sample is None:
            return None
        mount = self._laser.pose() if hasattr(self._laser, "pose") else Pose2d()
        robot: Pose2d = sample.pose
        return robot.compose(mount)


def _lookup(options: ConfigNode, devices: Mapping[str, Any], key: str, address: str) -> Any:
    try:
        address = format_address(*parse_address(address))
    except PshalError:
        raise options.error(address, "a device address like 'laser:0'", key) from None
    if address not in devices or not hasattr(devices[address], "latest"):
        have = ", ".join(sorted(devices)) or "none"
        raise options.error(address, f"the address of a device listed before this one on the "
                            f"same robot (built so far: {have})", key)
    return devices[address]


def _known_beacon(node: ConfigNode) -> KnownBeacon:
    node.check_keys({"id", "width", "x", "y"})
    beacon_id = node.integer("id", min=0)
    width = node.number("width", positive=True) if node.has("width") else None
    has_x, has_y = node.has("x"), node.has("y")
    if has_x != has_y:
        raise node.error(node.value, "both x and y (metres) for a beacon at a known place")
    x = node.number("x") if has_x else None
    y = node.number("y") if has_y else None
    if width is None and x is None:
        raise node.error(node.value, "a beacon with an id and a width (m) or a position x, y (m)")
    return KnownBeacon(beacon_id, width, x, y)
