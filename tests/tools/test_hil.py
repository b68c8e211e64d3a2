"""Hardware in the loop: a simulated Pioneer driven through the fake devices and the real
drivers moves as it does when its controller steps directly on the simulator, and the scans and
blobs its controller gets are the simulator's.

One HIL run of a scripted controller (a fixed sequence of velocities by time) is shared by the
tests of the module; the reference runs are lockstep runs of the same script on the same world.
"""

from __future__ import annotations

import argparse
import math
import re
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from pshal.drivers.p2os.kinematics import inverse, speed_turn, vel2_wheels
from pshal.drivers.p2os.params import ROBOT_PARAMS
from pshal.drivers.p2os.protocol import Command as P2osCommand
from pshal.hal.errors import ConfigError
from pshal.hal.geometry import Pose2d
from pshal.hal.hardware import load_robot_file
from pshal.hal.interfaces.blobfinder import Blob, BlobfinderData
from pshal.hal.interfaces.fiducial import FiducialData
from pshal.hal.interfaces.laser import LaserData
from pshal.hal.robot import Robot
from pshal.sim_backend.world import SimBackend
from pshal.tools import cmd_hil, session
from pshal.tools.cli import main
from pshal.tools.hil import HilResult, HilRig, RunPaths, choose_robots, run_direct, run_hil

TICK_S = 0.1

#: (duration s, vx m/s, va rad/s): stand, straight, arc left, spin right, straight, stand.
SCRIPT: tuple[tuple[float, float, float], ...] = (
    (0.3, 0.0, 0.0), (1.5, 0.30, 0.0), (1.2, 0.20, 0.40), (0.8, 0.0, -0.60),
    (1.0, 0.30, 0.0), (0.5, 0.0, 0.0),
)
SCRIPT_S = sum(d for d, _, _ in SCRIPT)

#: A robot driven down the middle of the arena towards the sink, and a parked one ahead on
#: its left showing it its red left side and yellow rear.
WORLD = """
name: hil-test
arena: {size: [8, 6]}
beacons:
  - {name: source, id: 1, pose: [-3.4, 0.0], size: 0.15, reflect: 1}
  - {name: sink,   id: 2, pose: [3.4, 0.0],  size: 0.15, reflect: 1}
robots:
  - {name: driven, pose: [-2.0, 0.0, 0]}
  - {name: parked, pose: [0.0, 1.0, 90]}
"""


def command_at(elapsed_s: float) -> tuple[float, float]:
    tick = round(elapsed_s / TICK_S)
    for duration, vx, va in SCRIPT:
        if tick < round(duration / TICK_S):
            return vx, va
        tick -= round(duration / TICK_S)
    return 0.0, 0.0


def as_p2os_drives(vx: float, va: float) -> tuple[float, float]:
    """The velocity a Pioneer 2DX actually drives for a command through the p2os driver:
    mm/s and whole °/s (Player's conversion), then VEL2 wheel speeds in units of 20 mm/s
    truncated toward zero."""
    prm = ROBOT_PARAMS["p2dx"]
    speed, turn = speed_turn(vx, va, max_speed_m_s=0.5, max_turn_rad_s=math.pi / 2)
    right, left = vel2_wheels(speed, turn, prm, max_speed_mm_s=500.0)
    left_mm, right_mm = left * prm.vel2_divisor, right * prm.vel2_divisor
    return (left_mm + right_mm) / 2000.0, (right_mm - left_mm) * prm.diff_conv / 2.0


@dataclass
class Received:
    scans: list[LaserData] = field(default_factory=list)
    blobs: list[BlobfinderData] = field(default_factory=list)
    fiducials: list[FiducialData] = field(default_factory=list)
    poses: list[Pose2d] = field(default_factory=list)


class Scripted:
    """Commands :data:`SCRIPT` by the time since its first step; keeps what its sensors gave."""

    def __init__(self, robot: Robot, quantise: bool = False, stop_after_s: float | None = None
                 ) -> None:
        self.position = robot.position2d()
        self.robot = robot
        self.quantise = quantise
        self.stop_after_s = stop_after_s
        self.t0: float | None = None
        self.last_command_wall: float | None = None
        self.got = Received()

    def step(self, now: float) -> None:
        if self.t0 is None:
            self.t0 = now
            self.position.set_motor_power(True)
        elapsed = now - self.t0
        self._keep_samples()
        if self.stop_after_s is not None:
            if elapsed <= self.stop_after_s:
                self.position.set_cmd_vel(0.3, 0.0)
                self.last_command_wall = time.monotonic()
            return  # then it goes quiet: no more commands at all
        vx, va = command_at(elapsed)
        if self.quantise:
            vx, va = as_p2os_drives(vx, va)
        self.position.set_cmd_vel(vx, va)

    def _keep_samples(self) -> None:
        odometry = self.position.latest()
        if odometry is not None:
            self.got.poses.append(odometry.pose)
        scan = self.robot.laser().latest()
        if scan is not None and (not self.got.scans or self.got.scans[-1].id != scan.id):
            self.got.scans.append(scan)
        blobs = self.robot.blobfinder().latest()
        if blobs is not None and (not self.got.blobs or self.got.blobs[-1] is not blobs):
            self.got.blobs.append(blobs)
        fiducial = self.robot.fiducial().latest()
        if fiducial is not None:
            self.got.fiducials.append(fiducial)


def factory(quantise: bool = False, stop_after_s: float | None = None) -> Any:
    made: list[Scripted] = []

    def make(robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]) -> Scripted:
        made.append(Scripted(robot, quantise, stop_after_s))
        return made[-1]

    make.made = made  # type: ignore[attr-defined]
    return make


@dataclass
class SimSeen:
    """What the simulator produced for the driven robot, tick by tick (from its thread)."""

    scans: list[LaserData] = field(default_factory=list)
    blobs: list[tuple[Blob, ...]] = field(default_factory=list)
    motion: list[tuple[float, float]] = field(default_factory=list)  # (wall s, true speed m/s)
    odometry: list[Pose2d] = field(default_factory=list)  # the simulated odometry's pose
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, sim: SimBackend) -> None:
        robot = sim.robots[0]
        scan, blobs = robot.laser().latest(), robot.blobfinder().latest()
        vx = robot.position2d().latest()
        with self.lock:
            if scan is not None:
                self.scans.append(scan)
            if blobs is not None:
                self.blobs.append(blobs.blobs)
            if vx is not None:
                self.motion.append((time.monotonic(), abs(vx.velocity.vx)))
                self.odometry.append(vx.pose)


@dataclass
class Hil:
    result: HilResult
    got: Received
    seen: SimSeen
    direct: RunPaths
    direct_quantised: RunPaths


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hil") / "world.yaml"
    path.write_text(WORLD, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def hil(world: Path) -> Hil:
    seen = SimSeen()
    scripted = factory()
    result = run_hil(world, seed=3, controller=scripted, duration_s=SCRIPT_S, robots=["driven"],
                     on_sim_step=seen)
    direct = run_direct(world, seed=3, controller=factory(), duration_s=SCRIPT_S,
                        robots=["driven"])
    quantised = run_direct(world, seed=3, controller=factory(quantise=True),
                           duration_s=SCRIPT_S, robots=["driven"])
    return Hil(result, scripted.made[0].got, seen, direct, quantised)


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    yaw = abs(math.remainder(float(a[2] - b[2]), math.tau))
    return math.hypot(a[0] - b[0], a[1] - b[1]), yaw


def path_apart_m(a: np.ndarray, b: np.ndarray) -> float:
    """The symmetric Hausdorff distance between two paths of (x, y) points (m): time-free,
    so a command that took effect a tick later elsewhere does not count twice."""
    d = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def test_the_script_moves_the_robot(hil: Hil) -> None:
    # Otherwise the comparisons below would hold for a robot that never moved.
    assert hil.direct.distance_m()[0] > 0.8  # 0.45 + 0.24 + 0.3 m of straight and arc
    assert hil.result.distance_m()[0] > 0.8


# Timing tolerance. Under HIL a command reaches the world through the driver's reader thread
# (≤ 20 ms), the pty and the fake's thread (≤ 20 ms), then waits for the next world tick. The
# controller and the world both tick at 10 Hz on wall time, so every change of the script
# normally takes effect the same number of ticks after the lockstep run's, and a robot that
# starts from rest then drives the very same path (measured: bit-identical on an idle machine).
# Jitter on a loaded machine can make one change take effect a tick earlier or later than its
# neighbours: the segment before it gains a tick and the one after loses one, so the robot
# turns |Δω|·0.1 s more or less (≤ 0.095 rad, at the arc → spin change, 0.39 → −0.56 rad/s)
# and moves |Δv|·0.1 s (≤ 0.03 m), and the heading error bends the rest of the path (≤ 0.3 m)
# by ≤ 0.03 m. The tolerances allow one such slip in heading and two in position. (Measured
# with two CPU hogs beside the test: 0 in one run, 0.062 m and 0.056 rad in another.)
TIMING_M, TIMING_RAD = 0.12, 0.15
# The quantisation of the p2os units on top: whole °/s and 20 mm/s wheel steps make the arc
# 0.19 m/s, 0.39 rad/s instead of 0.20, 0.40 and the spin 0.56 rad/s instead of 0.60 — 0.03
# rad of heading after the spin, a few cm of position by the end (measured: 0.012 m, 0.022
# rad).
QUANTISATION_M, QUANTISATION_RAD = 0.05, 0.05


def test_the_robot_ends_where_the_same_drives_take_it_without_the_devices(hil: Hil) -> None:
    apart_m, apart_rad = pose_error(hil.result.final_poses[0],
                                    hil.direct_quantised.final_poses[0])
    assert apart_m < TIMING_M
    assert apart_rad < TIMING_RAD


def test_the_path_through_the_devices_follows_the_direct_path(hil: Hil) -> None:
    apart = path_apart_m(hil.result.paths[:, 0, :2], hil.direct_quantised.paths[:, 0, :2])
    assert apart < TIMING_M


def test_the_commands_only_lose_the_p2os_units_precision(hil: Hil) -> None:
    apart_m, apart_rad = pose_error(hil.result.final_poses[0], hil.direct.final_poses[0])
    assert apart_m < TIMING_M + QUANTISATION_M
    assert apart_rad < TIMING_RAD + QUANTISATION_RAD


def as_lms200(scan: LaserData) -> tuple[np.ndarray, np.ndarray]:
    """What an LMS200 at 180°/0.5° reports for the simulator's scan: each of its 361 beams
    takes the nearest simulated beam."""
    beams = np.radians(-90.0 + 0.5 * np.arange(361))
    i = np.clip(np.rint((beams - scan.min_angle) / scan.resolution).astype(int), 0,
                scan.ranges.size - 1)
    return np.asarray(scan.ranges, np.float64)[i], np.asarray(scan.intensity)[i]


def test_every_scan_the_controller_got_is_a_simulated_scan_to_the_millimetre(hil: Hil) -> None:
    with hil.seen.lock:
        simulated = [as_lms200(s) for s in hil.seen.scans]
    assert len(hil.got.scans) >= 0.8 * SCRIPT_S * 5  # the LMS streams at 5 Hz
    for scan in hil.got.scans:
        assert (scan.ranges.size, scan.resolution) == (361, pytest.approx(math.radians(0.5)))
        got = np.asarray(scan.ranges, np.float64)
        match = [np.abs(got - ranges).max() <= 0.0005 + 1e-6 and np.array_equal(
            scan.intensity, bits) for ranges, bits in simulated]
        assert any(match), f"scan {scan.id} matches no simulated scan"


def test_the_odometry_the_controller_got_is_the_simulators_to_the_encoder_resolution(
        hil: Hil) -> None:
    # The p2os driver zeroes the robot's odometry at start-up (SETO) while the robot stands
    # where it started and reads it from the pose the fleet file gives (where the simulated
    # odometry stood), so its poses are the simulated odometry's in the world's frame, moved
    # in P2OS units: 0.84 mm per count for x and y, 2π/4096 rad for the heading.
    prm = ROBOT_PARAMS["p2dx"]
    (robot,) = yaml.safe_load(hil.result.robot_file)["robots"]
    x, y, yaw_deg = robot["pose"]
    start = Pose2d(x, y, math.radians(yaw_deg))
    with hil.seen.lock:
        first = hil.seen.odometry[0]
        assert (first.x, first.y, first.yaw) == pytest.approx((start.x, start.y, start.yaw))
        simulated = np.array([[p.x, p.y, p.yaw] for p in
                              (inverse(start).compose(q) for q in hil.seen.odometry)])
    assert np.ptp(simulated[:, 0]) > 0.5  # it drove
    for pose in (inverse(start).compose(p) for p in hil.got.poses):
        dx = np.abs(simulated[:, 0] - pose.x)
        dy = np.abs(simulated[:, 1] - pose.y)
        dyaw = np.abs(np.remainder(simulated[:, 2] - pose.yaw + np.pi, 2 * np.pi) - np.pi)
        close = ((dx <= prm.dist_conv / 2000 + 1e-9) & (dy <= prm.dist_conv / 2000 + 1e-9)
                 & (dyaw <= prm.angle_conv / 2 + 1e-9))
        assert close.any(), f"{pose} is no simulated odometry pose"


def test_the_beacons_reflector_bits_reach_the_controller(hil: Hil) -> None:
    assert any(int(s.intensity.max()) >= 1 for s in hil.got.scans)


def test_the_sink_is_identified_through_the_laser(hil: Hil) -> None:
    seen = {item.id for f in hil.got.fiducials for item in f.items}
    assert 2 in seen


def test_blobs_arrive_through_acts_as_the_simulated_camera_saw_them(hil: Hil) -> None:
    with hil.seen.lock:
        simulated = {tuple((b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom)
                           for b in blobs) for blobs in hil.seen.blobs}
    frames = [data for data in hil.got.blobs if data.blobs]
    assert frames, "no blobs came through ACTS"
    assert {(d.width, d.height) for d in frames} == {(80, 60)}
    colours = {b.color for d in frames for b in d.blobs}
    assert colours >= {0xFF0000, 0xFFFF00}  # the parked robot's red side and yellow rear
    for data in frames:
        got = tuple((b.id, b.color, b.area, b.x, b.y, b.left, b.right, b.top, b.bottom)
                    for b in data.blobs)
        assert got in simulated


def test_the_links_were_clean(hil: Hil) -> None:
    (traffic,) = hil.result.traffic
    assert (traffic.link_errors, traffic.robot_watchdog_trips, traffic.watchdog_stops) == (
        0, 0, 0)
    assert traffic.sips >= 0.8 * SCRIPT_S * 10


def test_a_controller_that_goes_quiet_is_stopped_by_the_p2os_watchdog(world: Path) -> None:
    seen = SimSeen()
    quiet = factory(stop_after_s=0.5)
    with HilRig(world, seed=3, robots=["driven"], on_sim_step=seen) as rig:
        result = rig.run(rig.build_controllers(quiet), duration_s=1.6)
    last_command = quiet.made[0].last_command_wall
    assert last_command is not None
    with seen.lock:
        after = [(t - last_command, v) for t, v in seen.motion if t > last_command]
    moving = [dt for dt, v in after if v > 0.05]
    stopped = [dt for dt, v in after if v < 0.005]
    # The driver waits watchdog_s = 0.5 s after the last command; then ≤ 20 ms to send, ≤ 20 ms
    # for the fake to read, up to one 100 ms tick until the world applies it and one more tick
    # in which the physics brakes (half speed, the one-sub-step command lag): ≤ 0.74 s, and
    # 0.1 s of scheduling slack. Measured here: 0.67–0.71 s.
    assert stopped and stopped[0] < 0.5 + 0.35, after
    assert moving and max(moving) > 0.35, after  # it kept the last command until then
    assert result.traffic[0].watchdog_stops == 1
    assert result.traffic[0].robot_watchdog_trips == 0


class InterruptedDriving:
    """Drives at 0.3 m/s, then Ctrl-C arrives in the middle of its fifth step."""

    def __init__(self, robot: Robot, rng: np.random.Generator, options: Mapping[str, Any]
                 ) -> None:
        self.position = robot.position2d()
        self.steps = 0

    def step(self, now: float) -> None:
        self.steps += 1
        if self.steps == 1:
            self.position.set_motor_power(True)
        if self.steps == 5:
            raise KeyboardInterrupt
        self.position.set_cmd_vel(0.3, 0.0)


def test_ctrl_c_stops_the_simulated_robot_and_closes_every_link(world: Path) -> None:
    with HilRig(world, seed=3, robots=["driven"]) as rig:
        assert rig.sim is not None and rig.backend is not None
        controllers = rig.build_controllers(InterruptedDriving)
        with pytest.raises(KeyboardInterrupt):
            rig.run(controllers, duration_s=5.0)
        # The drivers stopped the robot through the fake before the world stopped stepping.
        (fake,) = rig.p2os_fakes
        assert any(c.number == P2osCommand.VEL2 and c.arg != (0, 0) for c in fake.commands)
        assert (fake.motors_enabled, fake.wheel_speeds_mm_s) == (False, (0.0, 0.0))
        assert (rig.sim.commands.vx[0], rig.sim.commands.power[0]) == (0.0, False)
        assert [getattr(d, "connected", False) for d in rig.backend.drivers] == [False] * 4
        threads = [rig.p2os_fakes[0].thread, rig.sick_fakes[0].thread,
                   rig.acts_fakes[0].thread]
        assert all(t is not None and t.is_alive() for t in threads)
    assert not any(t.is_alive() for t in threads if t is not None)
    assert not rig.sim.active


def test_pshal_hil_prints_the_fakes_endpoints_and_the_comparison(
        world: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    cmd_hil.register(parser.add_subparsers())
    saved = tmp_path / "fleet.yaml"
    args = parser.parse_args(["hil", str(world), "--robots", "driven", "--duration", "0.5",
                              "--write-robot-file", str(saved)])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    fleet = yaml.safe_load(saved.read_text(encoding="utf-8"))
    (robot,) = fleet["robots"]
    devices = robot["devices"]
    assert (f"driven: fake P2OS robot on {devices['position2d:0']['port']}, fake SICK LMS200 on "
            f"{devices['laser:0']['port']}, fake ACTS server on 127.0.0.1:"
            f"{devices['blobfinder:0']['port']}") in out
    assert "vs directly on the simulator" in out
    assert re.search(r"│\s+driven\s+│", out)


@pytest.mark.parametrize(("robots", "chosen"), [(1, [0]), (2, [0, 1]), (["parked"], [1]),
                                                ("parked", [1]), (["parked", "driven"], [1, 0])])
def test_robots_are_chosen_by_count_or_by_name(world: Path, robots: Any,
                                               chosen: list[int]) -> None:
    assert choose_robots(SimBackend.from_file(world), robots) == chosen


@pytest.mark.parametrize("robots", [0, 3, ["nobody"], ["driven", "driven"], []])
def test_choosing_robots_the_world_does_not_have_names_them(world: Path, robots: Any) -> None:
    with pytest.raises(ConfigError, match="--robots"):
        choose_robots(SimBackend.from_file(world), robots)


def test_serving_steps_the_world_at_real_time_behind_the_fakes(world: Path) -> None:
    with HilRig(world, seed=3, robots=["driven"]) as rig:
        started = time.monotonic()
        paths = rig.serve(duration_s=0.5)
        took = time.monotonic() - started
        (fake,) = rig.p2os_fakes
        assert fake.thread is not None and fake.thread.is_alive()  # still there to be driven
    ticks = len(paths.times_s) - 1
    assert 0.5 <= took < 1.5
    assert 3 <= ticks <= 6  # 100 ms ticks: never faster than real time, late under load
    assert paths.distance_m()[0] == 0.0


# -- pshal hil: bad values are one line naming the option and the value ------------------------

HIL_BAD_VALUES = [
    ("--rate", "0"), ("--rate", "-1"), ("--sick-rate", "0"), ("--sick-rate", "76"),
    ("--duration", "-1"), ("--duration", "inf"), ("--seed", "-1"), ("--robots", "0"),
    ("--robots", "r0,,r1"),
]


def one_error_line(err: str) -> str:
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert err.startswith("pshal hil: error: "), err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(("option", "value"), HIL_BAD_VALUES,
                         ids=[f"{o}={v}" for o, v in HIL_BAD_VALUES])
def test_pshal_hil_refuses_a_bad_value_in_one_line_naming_it(
        option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["hil", option, value])
    assert exit_.value.code == 2
    err = one_error_line(capsys.readouterr().err)
    assert f"argument {option}: " in err and repr(value) in err


def test_pshal_hil_runs_for_no_time_only_when_serving(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert main(["hil", "--duration", "0"]) == 2
    assert "--duration 0: " in one_error_line(capsys.readouterr().err)


def test_pshal_hil_refuses_a_rate_whose_one_step_outlasts_the_run(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hil", "--rate", "0.5", "--duration", "1"]) == 2
    assert "--rate 0.5: " in one_error_line(capsys.readouterr().err)


def test_pshal_hil_names_a_robot_the_world_does_not_have(
        world: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hil", str(world), "--robots", "driven,nobody", "--duration", "0.5"]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert "--robots: got 'nobody'" in err and "driven, parked" in err


def test_pshal_hil_names_an_unknown_controller_before_starting_the_fakes(
        world: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hil", str(world), "--controller", "nope", "--duration", "0.5"]) == 2
    captured = capsys.readouterr()
    assert "unknown controller 'nope'" in one_error_line(captured.err)
    assert captured.out == ""   # no fake was announced


def test_pshal_hil_does_not_overwrite_a_file_without_force(
        world: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    saved = tmp_path / "fleet.yaml"
    saved.write_text("mine\n", encoding="utf-8")
    assert main(["hil", str(world), "--write-robot-file", str(saved), "--duration", "0.5"]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert f"--write-robot-file: {str(saved)!r} exists; pass --force" in err
    assert saved.read_text(encoding="utf-8") == "mine\n"


def test_pshal_hil_overwrites_a_file_with_force(
        world: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    saved = tmp_path / "fleet.yaml"
    saved.write_text("mine\n", encoding="utf-8")
    assert main(["hil", str(world), "--serve", "--duration", "0.2", "--robots", "driven",
                 "--write-robot-file", str(saved), "--force"]) == 0
    (robot,) = yaml.safe_load(saved.read_text(encoding="utf-8"))["robots"]
    assert robot["name"] == "driven"
    assert f"fleet file written to {saved}" in capsys.readouterr().out


def test_pshal_hil_never_writes_the_fleet_file_over_its_world(
        world: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = world.read_text(encoding="utf-8")
    assert main(["hil", str(world), "--serve", "--duration", "0.2",
                 "--write-robot-file", str(world), "--force"]) == 2
    assert "is an input of this command" in one_error_line(capsys.readouterr().err)
    assert world.read_text(encoding="utf-8") == before


def test_the_fleet_file_a_hil_rig_writes_knows_the_world_as_the_simulator_tells_it(
        world: Path, tmp_path: Path) -> None:
    with HilRig(world, robots=2) as rig:
        assert rig.sim is not None
        context = session.sim_context(rig.sim)
        standing = [r.position2d().latest() for r in rig.sim.robots]
        saved = tmp_path / "fleet.yaml"
        saved.write_text(rig.robot_file, encoding="utf-8")
        backend = load_robot_file(saved)
    assert [r.name for r in backend.robots] == ["driven", "parked"]
    assert backend.context()["beacons"] == context["beacons"]
    assert backend.context()["arena_size"] == pytest.approx(context["arena_size"])
    for pose, sample in zip(backend.start_poses, standing, strict=True):
        assert pose is not None and sample is not None
        assert (pose.x, pose.y, pose.yaw) == pytest.approx(
            (sample.pose.x, sample.pose.y, sample.pose.yaw))


def test_a_camera_larger_than_acts_reports_is_named_in_the_world_file(tmp_path: Path) -> None:
    path = tmp_path / "big-camera.yaml"
    path.write_text(WORLD + "blobfinder: {image: [5000, 60]}\n", encoding="utf-8")
    with (pytest.raises(ConfigError,
                        match=r"big-camera\.yaml: blobfinder\.image: got \[5000, 60\]"),
          HilRig(path)):
        pass


class Still:
    """A controller that never commands."""

    def step(self, now: float) -> None:
        pass


def _drawing(draws: list[int]) -> Any:
    """A controller factory that notes each robot's first draw from its random stream."""
    def factory(robot: Any, rng: Any, options: Any) -> Any:
        draws.append(int(rng.integers(1 << 62)))
        return Still()
    return factory


def test_a_robot_draws_the_stream_of_its_place_in_the_world_under_hil_and_directly(
        world: Path) -> None:
    from pshal.hal.controller import robot_rngs

    # Only the second robot chosen: it draws what it draws in a simulation of the whole world.
    expected = [int(robot_rngs(4, 2)[1].integers(1 << 62))]
    hil_draws: list[int] = []
    with HilRig(world, 4, ["parked"]) as rig:
        rig.build_controllers(_drawing(hil_draws))
    direct_draws: list[int] = []
    run_direct(world, 4, _drawing(direct_draws), duration_s=0.1, robots=["parked"])
    assert hil_draws == direct_draws == expected
