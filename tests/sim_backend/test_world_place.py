"""SimWorld.place: a robot put somewhere at once (what Player's simulation SET_POSE2D asks)."""

from __future__ import annotations

import numpy as np
import pytest

from pshal.hal.errors import CommandError
from pshal.hal.geometry import Pose2d
from pshal.sim_backend.world import SimBackend


@pytest.fixture
def world() -> SimBackend:
    w = SimBackend.from_file(None, seed=1)   # the paper's arena: 8 × 6 m, r0 at (-2, -1.5)
    w.activate()
    return w


def test_place_moves_truth_and_sensors_not_odometry(world: SimBackend) -> None:
    r0 = world.robots[0]
    odo_before = r0.position2d().latest().pose
    scan_before = np.array(r0.laser().latest().ranges)
    world.place("r0", Pose2d(0.5, 0.0, 1.0))
    truth = world.truth_poses()[0]
    assert truth == pytest.approx([0.5, 0.0, 1.0])
    assert r0.groundtruth().latest().pose.x == pytest.approx(0.5)
    assert not np.allclose(np.array(r0.laser().latest().ranges), scan_before)
    assert r0.position2d().latest().pose == odo_before         # odometry is not reset
    for _ in range(5):                                          # at rest: it stays there
        world.step()
    assert world.truth_poses()[0] == pytest.approx([0.5, 0.0, 1.0], abs=1e-3)
    assert world.truth_poses()[1] == pytest.approx([-1.0, 1.5, 0.0], abs=1e-3)


def test_place_wraps_yaw(world: SimBackend) -> None:
    world.place("r1", Pose2d(0.0, 0.5, 4.0))
    assert world.truth_poses()[1][2] == pytest.approx(4.0 - 2 * np.pi)


@pytest.mark.parametrize(("name", "pose", "why"), [
    ("r0", Pose2d(3.95, 0.0, 0.0), "overlaps an obstacle"),       # through the east wall
    ("r0", Pose2d(-3.4, 0.0, 0.0), "overlaps an obstacle"),       # on the source beacon
    ("r0", Pose2d(-1.0, 1.5, 0.0), "overlaps another robot"),     # on r1
    ("r0", Pose2d(9.0, 0.0, 0.0), "outside the arena"),
    ("r0", Pose2d(float("nan"), 0.0, 0.0), "not finite"),
    ("r9", Pose2d(0.0, 0.0, 0.0), "no robot named 'r9'"),
])
def test_place_refused_moves_nothing(world: SimBackend, name: str, pose: Pose2d,
                                     why: str) -> None:
    before = world.truth_poses()
    seq = world.frame.seq
    with pytest.raises(CommandError, match=why) as info:
        world.place(name, pose)
    assert "\n" not in str(info.value)
    assert np.array_equal(world.truth_poses(), before)
    assert world.frame.seq == seq
    world.step()                    # the refused pose left no trace in the physics
    assert world.truth_poses() == pytest.approx(before, abs=1e-6)
