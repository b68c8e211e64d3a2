"""A simulated run with sonar, bumpers and power records them and replays them: ``pshal run
WORLD --controller X --record r.mcap`` then ``pshal replay r.mcap --controller X`` matches
every command, with X a controller that drives by those three devices only
(``plugins/sonar_bumper.py``, by ``module:factory`` from its folder), in real processes."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

from pshal.sim_backend.worldfile import shipped_world_path

PLUGINS = Path(__file__).resolve().parent / "plugins"
WORLD = str(shipped_world_path("sonar_demo"))
# Stop at 0.3 m of sonar echo (robots still bump into each other and walls while turning),
# and stop for good once the battery has lost 2 mV (14.4 s at the world's 0.5 V/h).
OPTIONS = ["--set", "stop_m=0.3", "--set", "low_volts=12.598"]


def pshal(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pshal", *args], cwd=PLUGINS,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, object]]:
    log = tmp_path_factory.mktemp("sonar_log") / "r.mcap"
    done = pshal("run", WORLD, "--controller", "sonar_bumper:make", "--duration", "20",
                 "--seed", "5", "--record", str(log), "--json", "--no-progress", *OPTIONS)
    assert done.returncode == 0, done.stderr
    return log, json.loads(done.stdout)


def test_the_run_used_all_three_devices(recorded: tuple[Path, dict[str, object]]) -> None:
    _, summary = recorded
    mean = summary["mean"]["controller"]  # type: ignore[index]
    assert mean["turns"] > 0 and mean["bumps"] > 0
    assert mean["volts"] < 12.598          # the battery stopped them before the end


def test_the_log_holds_every_sample_the_controllers_read(
        recorded: tuple[Path, dict[str, object]]) -> None:
    log, _ = recorded
    counts: Counter[str] = Counter()
    with log.open("rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] += 1
    for robot in ("r0", "r1", "r2", "r3", "r4"):
        # The controller reads each device once a tick, 200 ticks in 20 s.
        for address in ("sonar:0", "bumper:0", "power:0"):
            assert counts[f"/{robot}/{address}"] == 200


def test_a_replay_of_the_controller_matches_every_command(
        recorded: tuple[Path, dict[str, object]]) -> None:
    log, _ = recorded
    done = pshal("replay", str(log), "--controller", "sonar_bumper:make")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all 1000 commands match the log bit for bit" in done.stdout
