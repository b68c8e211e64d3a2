"""Ground truth (Player's ``simulation``/``gps`` role): the true pose of a simulated robot.

Only simulators provide it; controllers use it only to tag comms, as the paper's robots did with
GPS, never to navigate.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from pshal.hal.geometry import Pose2d
from pshal.hal.interfaces.codec import CDR_LE, check_cdr, loads, ros2msg_schema
from pshal.hal.interfaces.codec import num as _num
from pshal.hal.interfaces.spec import Codec, Device, InterfaceSpec


@dataclass(frozen=True, slots=True)
class GroundTruthData:
    timestamp: float
    pose: Pose2d


@runtime_checkable
class GroundTruth(Device, Protocol):
    address: str

    def latest(self) -> GroundTruthData | None:
        ...


# -- in a log -------------------------------------------------------------------------------

#: The exact ground-truth channel is ROS 2 CDR, as position2d's.
GROUNDTRUTH_CDR = struct.Struct("<4s4d")
pack_groundtruth = GROUNDTRUTH_CDR.pack
GROUNDTRUTH_ROS2MSG = (
    b"# true pose in the world frame (m, rad); simulators only (pshal); t = timestamp (s)\n"
    b"float64 t\nfloat64 x\nfloat64 y\nfloat64 yaw\n")


def encode_groundtruth(s: GroundTruthData) -> dict[str, Any]:
    """The JSON form (logs written before ground truth was CDR)."""
    return {"t": s.timestamp, "x": s.pose.x, "y": s.pose.y, "yaw": s.pose.yaw}


def decode_groundtruth(d: Mapping[str, Any]) -> GroundTruthData:
    return GroundTruthData(_num(d["t"]), Pose2d(_num(d["x"]), _num(d["y"]), _num(d["yaw"])))


def encode_groundtruth_cdr(s: GroundTruthData) -> bytes:
    """The exact ground-truth message (:data:`GROUNDTRUTH_CDR`)."""
    return pack_groundtruth(CDR_LE, s.timestamp, s.pose.x, s.pose.y, s.pose.yaw)


def decode_groundtruth_message(data: bytes) -> GroundTruthData:
    """An exact ground-truth message: CDR, or the JSON of older logs."""
    if data[:1] == b"{":
        return decode_groundtruth(loads(data))
    check_cdr(data, GROUNDTRUTH_CDR, "groundtruth")
    _, t, x, y, yaw = GROUNDTRUTH_CDR.unpack(data)
    return GroundTruthData(t, Pose2d(x, y, yaw))


SPEC = InterfaceSpec(
    name="groundtruth", code=None, data=GroundTruthData, protocol=GroundTruth,
    codec=Codec(encode_groundtruth_cdr, decode_groundtruth_message),
    schema=ros2msg_schema("pshal_msgs/msg/GroundTruthData", GROUNDTRUTH_ROS2MSG),
)
