"""Backends and drivers are found by name, each in a table of its own, and imported only when
used."""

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
        "pshal.hal.registry.available(); pshal.hal.registry.drivers(); "
        "pshal.hal.registry.backends(); "
        "print(sorted({'.'.join(m.split('.')[:2]) for m in sys.modules} & "
        "{'pshal.drivers', 'pshal.sim_backend', 'pshal.controllers', 'pshal.tools', "
        "'serial', 'pymunk'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_a_driver_and_a_backend_are_loaded_each_from_its_own_table() -> None:
    assert registry.load_driver("laserbeacon").__name__ == "LaserBeaconFiducial"
    assert registry.load_backend("replay").__name__ == "ReplayBackend"
    assert registry.drivers()["p2os"] == "pshal.drivers.p2os.driver:P2osDriver"
    assert "sim" not in registry.drivers() and "p2os" not in registry.backends()


def test_an_unknown_driver_lists_the_drivers_and_the_nearest() -> None:
    with pytest.raises(registry.UnknownDriverError) as caught:
        registry.load_driver("sicklms2000")
    err = caught.value
    assert (err.backend, "sim" in err.known, "sicklms200" in err.known) == (False, False, True)
    assert "did you mean 'sicklms200'?" in str(err)


def test_a_backend_asked_for_as_a_driver_says_it_is_a_backend() -> None:
    with pytest.raises(registry.UnknownDriverError, match="'sim' is a backend, not a driver"
                       ) as caught:
        registry.load_driver("sim")
    assert caught.value.backend is True


def test_either_name_still_loads_through_load() -> None:
    assert registry.load("sim").__name__ == "SimBackend"
    assert registry.load("acts").__name__ == "ActsDriver"
