"""The Foxglove views of a robot's samples, the one implementation of them: a scan in the
robot's base frame, the odometric pose, the transforms ``world → <robot>/odom →
<robot>/base_link`` and the true pose (the messages of :mod:`hal.logschema`'s ``fox_*``).
The recorder draws them for wrapped devices, the writer process for the simulator's frames,
``pshal log views`` afterwards."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from pshal.hal import logschema as ls
from pshal.hal.geometry import Pose2d


class JsonWriter(Protocol):
    """Where views go: a recorder, or the writer process's file."""

    def write_json(self, topic: str, schema: str, message: Any, log_ns: int,
                   publish_ns: int | None = None, channel_metadata: Mapping[str, str] = {}
                   ) -> None: ...


class Views:
    """Writes the Foxglove views of one robot's samples (scan in its base frame, odometric
    pose, transforms ``world → <robot>/odom → <robot>/base_link``, true pose)."""

    def __init__(self, recorder: JsonWriter, robot: str, mounts: Mapping[str, Pose2d]
                 ) -> None:
        self.recorder = recorder
        self.robot = robot
        self.mounts = mounts
        self._truth: Pose2d | None = None
        self._world_odom_sent = False

    def write(self, interface: str, address: str, topic: str, meta: Mapping[str, str],
              sample: Any, ns: int, seen: int) -> int:
        """Write the views of one sample; returns how many messages that took."""
        rec, name = self.recorder, self.robot
        if interface == "laser":
            mount = self.mounts.get(address, Pose2d())
            rec.write_json(topic + "/scan", "foxglove.LaserScan",
                           ls.fox_laser_scan(sample, ns, f"{name}/base_link", mount), ns, seen,
                           meta)
            return 1
        if interface == "position2d" and address == "position2d:0":
            odom = sample.pose
            rec.write_json(topic + "/pose", "foxglove.PoseInFrame",
                           ls.fox_pose_in_frame(odom, ns, f"{name}/odom"), ns, seen, meta)
            tf = f"/{name}/tf"
            written = 3
            if self._truth is not None:
                world_odom = self._truth.compose(ls.inverse(odom))
                rec.write_json(tf, "foxglove.FrameTransform",
                               ls.fox_transform(ls.WORLD_FRAME, f"{name}/odom", world_odom, ns),
                               ns, seen, meta)
            elif not self._world_odom_sent:
                rec.write_json(tf, "foxglove.FrameTransform",
                               ls.fox_transform(ls.WORLD_FRAME, f"{name}/odom", Pose2d(), ns),
                               ns, seen, meta)
                self._world_odom_sent = True
            else:
                written = 2
            rec.write_json(tf, "foxglove.FrameTransform",
                           ls.fox_transform(f"{name}/odom", f"{name}/base_link", odom, ns),
                           ns, seen, meta)
            return written
        if interface == "groundtruth":
            self._truth = sample.pose
            rec.write_json(topic + "/pose", "foxglove.PoseInFrame",
                           ls.fox_pose_in_frame(sample.pose, ns, ls.WORLD_FRAME), ns, seen,
                           meta)
            return 1
        return 0
