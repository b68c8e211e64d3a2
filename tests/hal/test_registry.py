"""Backends are found by name and imported only when used."""

import subprocess
import sys

import pytest

from pshal.hal import registry


def test_known_names_are_listed_without_importing_them() -> None:
    table = registry.available()
    assert table["sim"] == "pshal.sim_backend.world:SimBackend"
    assert "p2os" in table and "sicklms200" in table


def test_resolve_imports_module_and_attribute() -> None:
    assert registry.resolve("pshal.hal.clock:SimClock").__name__ == "SimClock"


def test_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(registry.UnknownBackendError, match="known: .*sim"):
        registry.load("warp-drive")


@pytest.mark.parametrize("bad", ["nocolon", ":Class", "module:"])
def test_malformed_target(bad: str) -> None:
    with pytest.raises(registry.UnknownBackendError, match="module:Class"):
        registry.resolve(bad)


def test_missing_attribute_is_reported() -> None:
    with pytest.raises(registry.UnknownBackendError, match="has no 'Nope'"):
        registry.resolve("pshal.hal.clock:Nope")


def test_importing_hal_imports_no_backend() -> None:
    code = (
        "import sys, pshal.hal, pshal.hal.registry, pshal.hal.hardware; "
        "pshal.hal.registry.available(); "
        "print(sorted({'.'.join(m.split('.')[:2]) for m in sys.modules} & "
        "{'pshal.drivers', 'pshal.sim_backend', 'pshal.controllers', 'pshal.tools', "
        "'serial', 'pymunk'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
