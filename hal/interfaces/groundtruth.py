"""Ground truth (Player's ``simulation``/``gps`` role): the true pose of a simulated robot.

Only simulators provide it; controllers use it only to tag comms, as the paper's robots did with
GPS, never to navigate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from pshal.hal.geometry import Pose2d


@dataclass(frozen=True, slots=True)
class GroundTruthData:
    timestamp: float
    pose: Pose2d


@runtime_checkable
class GroundTruth(Protocol):
    address: str

    def latest(self) -> GroundTruthData | None:
        ...
