"""A user's own controller, without editing pshal: ``--controller package.module:factory``
from the current folder, and a name in the ``pshal.controllers`` entry-point group, both run
from outside the checkout in a child process (real import paths, real package metadata); one
resolver, :func:`tools.session.controller_factory`, whose failures are one line naming what
failed. The example is the one docs/writing-a-controller.md shows."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from pshal.hal.errors import PshalError
from pshal.tools import session

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "docs" / "examples" / "my-controller"


def pshal(*args: str, cwd: Path, python: str = sys.executable,
          env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([python, "-m", "pshal", *args], cwd=cwd, capture_output=True,
                          text=True, env=env, timeout=300)


def user_project(tmp_path: Path) -> Path:
    """A copy of the documented example, in a folder of its own outside the checkout."""
    project = tmp_path / "my-controller"
    shutil.copytree(EXAMPLE, project, ignore=shutil.ignore_patterns("__pycache__"))
    return project


def site_with_entry_point(tmp_path: Path) -> Path:
    """A folder as pip leaves site-packages after installing the example: the package and its
    dist-info with the entry point."""
    site = tmp_path / "site"
    shutil.copytree(EXAMPLE / "mypkg", site / "mypkg",
                    ignore=shutil.ignore_patterns("__pycache__"))
    info = site / "mypkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mypkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pshal.controllers]\nmine = mypkg.mine:make\n")
    return site


def without_checkout(env: dict[str, str]) -> dict[str, str]:
    """The environment minus anything that would put the checkout on the import path."""
    return {k: v for k, v in env.items() if k != "PYTHONPATH"}


# -- package.module:factory -------------------------------------------------------------------

def test_a_factory_in_the_current_folder_runs_by_its_import_path(tmp_path: Path) -> None:
    project = user_project(tmp_path)
    done = pshal("run", "--controller", "mypkg.mine:make", "--duration", "20", "--json",
                 "--no-progress", cwd=project, env=without_checkout(dict(os.environ)))
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["controller"] == "mypkg.mine:make"
    assert all(isinstance(r["controller"]["stops"], int) for r in summary["robots"])
    assert "stops" in summary["legend"]


def test_the_users_controller_checks_its_options(tmp_path: Path) -> None:
    done = pshal("run", "--controller", "mypkg.mine:make", "--set", "stp_m=1", "--duration",
                 "1", "--no-progress", cwd=user_project(tmp_path),
                 env=without_checkout(dict(os.environ)))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "pshal run: error: mine options: stp_m: got 'stp_m'; expected one of: speed, "
        "stop_m, turn (did you mean 'stop_m'?)"]


def test_a_module_missing_from_the_current_folder_is_one_line(tmp_path: Path) -> None:
    done = pshal("run", "--controller", "nothere.mine:make", "--duration", "1",
                 "--no-progress", cwd=tmp_path, env=without_checkout(dict(os.environ)))
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert "'nothere.mine:make'" in line and "no module named 'nothere'" in line
    assert str(tmp_path) in line


@pytest.fixture
def in_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``tmp_path`` as the current folder, with the import path restored afterwards."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    return tmp_path


def test_a_module_in_the_current_folder_is_found(in_folder: Path) -> None:
    (in_folder / "a_plugin_cwd.py").write_text("def make(robot, rng, options):\n    pass\n")
    factory = session.controller_factory("a_plugin_cwd:make")
    assert factory.__module__ == "a_plugin_cwd"


def test_a_missing_factory_names_the_module_and_the_attribute(in_folder: Path) -> None:
    (in_folder / "a_plugin_noattr.py").write_text("def make(robot, rng, options):\n    pass\n")
    with pytest.raises(PshalError, match="module 'a_plugin_noattr' has no 'mkae'"):
        session.controller_factory("a_plugin_noattr:mkae")


def test_a_factory_that_is_not_callable_is_refused(in_folder: Path) -> None:
    (in_folder / "a_plugin_value.py").write_text("make = 3\n")
    with pytest.raises(PshalError, match="a_plugin_value:make is not callable"):
        session.controller_factory("a_plugin_value:make")


def test_a_module_whose_own_import_fails_says_what_it_lacks(in_folder: Path) -> None:
    (in_folder / "a_plugin_dep.py").write_text("import a_dependency_nobody_has\n")
    with pytest.raises(PshalError, match="importing 'a_plugin_dep' failed: No module named "
                                         "'a_dependency_nobody_has'"):
        session.controller_factory("a_plugin_dep:make")


def test_an_import_path_that_is_no_python_name_is_refused() -> None:
    with pytest.raises(PshalError, match="package.module:factory"):
        session.controller_factory("my-pkg:make")


def test_an_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(PshalError, match="unknown controller 'teleport'; known: .*transport, "
                                         "wander"):
        session.controller_factory("teleport")


# -- the pshal.controllers entry-point group --------------------------------------------------

def test_an_entry_point_runs_by_its_name(tmp_path: Path) -> None:
    site = site_with_entry_point(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = pshal("run", "--controller", "mine", "--duration", "5", "--json", "--no-progress",
                 cwd=elsewhere, env={**without_checkout(dict(os.environ)),
                                     "PYTHONPATH": str(site)})
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["controller"] == "mine"
    assert "stops" in summary["robots"][0]["controller"]


def test_help_lists_an_entry_point_without_importing_it(tmp_path: Path) -> None:
    site = site_with_entry_point(tmp_path)
    (site / "mypkg" / "mine.py").write_text("raise SystemExit('imported at --help')\n")
    done = pshal("run", "--help", cwd=tmp_path,
                 env={**without_checkout(dict(os.environ)), "PYTHONPATH": str(site)})
    assert done.returncode == 0, done.stderr
    assert "mine" in done.stdout and "mypkg.mine:make" in done.stdout


def test_unknown_name_lists_the_entry_points_too(tmp_path: Path) -> None:
    site = site_with_entry_point(tmp_path)
    done = pshal("run", "--controller", "nope", "--duration", "1", "--no-progress",
                 cwd=tmp_path, env={**without_checkout(dict(os.environ)),
                                    "PYTHONPATH": str(site)})
    assert done.returncode == 2
    assert "known: mine, transport, wander" in done.stderr


def test_an_entry_point_cannot_take_a_built_in_name(tmp_path: Path) -> None:
    site = site_with_entry_point(tmp_path)
    (site / "mypkg-0.1.dist-info" / "entry_points.txt").write_text(
        "[pshal.controllers]\nwander = mypkg.mine:make\n")
    done = pshal("run", "--controller", "wander", "--duration", "2", "--json",
                 "--no-progress", cwd=tmp_path,
                 env={**without_checkout(dict(os.environ)), "PYTHONPATH": str(site)})
    assert done.returncode == 0, done.stderr
    assert "stops" not in done.stdout


# -- a real, non-editable install -------------------------------------------------------------

@pytest.mark.slow
def test_non_editable_install_runs_the_users_controller_both_ways(tmp_path: Path) -> None:
    """A fresh venv, pshal installed from the checkout as a wheel would be (not editable), the
    user's project installed with its entry point, everything run from a folder of its own.
    The venv reuses this environment's third-party packages through a .pth line, which adds
    the folder without running the editable install's hooks in it (pip fetches only the
    build backend). Its first run compiles the sensor kernels afresh, and says so."""
    import sysconfig

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    python = str(env_dir / "bin" / "python")
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path("
                           "'purelib'))"], capture_output=True, text=True, check=True)
    (Path(site.stdout.strip()) / "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    env = {**without_checkout(dict(os.environ)), "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    for source in (REPO, user_project(tmp_path)):
        subprocess.run([python, "-m", "pip", "install", "--no-deps",
                        "--quiet", str(source)], check=True, env=env, cwd=tmp_path,
                       timeout=600)
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(EXAMPLE / "mypkg", elsewhere / "localpkg",
                    ignore=shutil.ignore_patterns("__pycache__"))
    where = subprocess.run([python, "-c", "import pshal.tools.cli as m; print(m.__file__)"],
                           capture_output=True, text=True, cwd=elsewhere, env=env)
    assert str(env_dir) in where.stdout, "pshal was not imported from the fresh install"
    by_name = pshal("run", "--controller", "mine", "--duration", "5", "--json",
                    "--no-progress", cwd=elsewhere, python=python, env=env)
    assert by_name.returncode == 0, by_name.stderr
    assert "stops" in json.loads(by_name.stdout)["legend"]
    assert "compiling the sensor kernels (first run only" in by_name.stderr
    by_path = pshal("run", "--controller", "localpkg.mine:make", "--duration", "5", "--json",
                    "--no-progress", cwd=elsewhere, python=python, env=env)
    assert by_path.returncode == 0, by_path.stderr
    assert json.loads(by_path.stdout)["controller"] == "localpkg.mine:make"
