"""The ``kernel`` fixture runs a test once per ray-casting kernel (compiled numba loops and plain
numpy), so both implementations are held to the same hand-computed geometry. Test modules of
sensor behaviour use it for every test (``pytestmark``)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pshal.sim_backend.sensors import _compiled, raycast

KERNELS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    not _compiled.AVAILABLE, reason="numba not installed"))]


@pytest.fixture(params=KERNELS)
def kernel(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    monkeypatch.setattr(raycast, "DEFAULT_KERNEL", request.param)
    yield request.param
