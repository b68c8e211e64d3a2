"""The layering of ARCHITECTURE.md holds: import-linter's contracts in pyproject.toml."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept() -> None:
    exe = shutil.which("lint-imports")
    if exe is None:
        pytest.fail("import-linter is not installed (pip install -e '.[dev]')")
    result = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "broken" in result.stdout and "0 broken" in result.stdout


def test_controllers_use_no_wall_clock_or_global_random() -> None:
    offenders = []
    for path in (ROOT / "controllers").rglob("*.py"):
        text = path.read_text()
        for banned in ("time.time(", "time.monotonic(", "np.random.seed", "np.random.rand(",
                       "import random\n", "datetime.now("):
            if banned in text:
                offenders.append(f"{path.name}: {banned.strip()}")
    assert not offenders, offenders


def test_python_version() -> None:
    assert sys.version_info >= (3, 11)
