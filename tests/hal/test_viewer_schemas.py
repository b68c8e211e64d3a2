"""Every JSON schema a recording embeds is one that Foxglove's and Lichtblick's JSON-schema
loader takes, so each channel shows in the viewers (not only the views).

The loader's rules, as the viewers document them: ``type`` is one string of boolean, string,
number, integer, object, array (no union such as ["number", "null"]); an array's ``items``
is one schema, never itself an array (no arrays of arrays); an enumeration is a ``oneOf`` of
numeric ``const`` values (no ``enum``, no ``anyOf``/``allOf``). The checker below applies
them to the schema as a schema (keywords), not to property names."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from recorder_fakes import FakeWorld, make_fake_wanderer

from pshal.hal import LockstepRunner, logschema, robot_rngs, running
from pshal.hal.decisions import attach_decision_sink
from pshal.hal.geometry import Pose2d
from pshal.hal.recorder import record_backend

TYPES = ("boolean", "string", "number", "integer", "object", "array")


def refusals(schema: Any, path: str = "$") -> list[str]:
    """What the viewers' loader would refuse in ``schema``, one line per place."""
    if not isinstance(schema, dict):
        return [f"{path}: a schema must be an object, not {schema!r:.40}"]
    out: list[str] = []
    kind = schema.get("type")
    if "type" in schema and (not isinstance(kind, str) or kind not in TYPES):
        out.append(f"{path}: type {kind!r} is not one of {', '.join(TYPES)}")
    for word in ("enum", "anyOf", "allOf"):
        if word in schema:
            out.append(f"{path}: {word!r} (an enumeration is a oneOf of numeric consts)")
    for i, option in enumerate(schema.get("oneOf", ())):
        if not (isinstance(option, dict) and isinstance(option.get("const"), int | float)
                and not isinstance(option.get("const"), bool)):
            out.append(f"{path}.oneOf[{i}]: not a numeric const")
    if kind == "array":
        items = schema.get("items")
        if not isinstance(items, dict):
            out.append(f"{path}: an array's items must be one schema, not {items!r:.40}")
        elif items.get("type") == "array":
            out.append(f"{path}: an array of arrays")
        else:
            out += refusals(items, f"{path}.items")
    for name, sub in schema.get("properties", {}).items():
        out += refusals(sub, f"{path}.properties.{name}")
    return out


def test_the_checker_refuses_what_the_viewers_refuse() -> None:
    assert refusals({"type": ["number", "null"]}) == [
        "$: type ['number', 'null'] is not one of boolean, string, number, integer, object, "
        "array"]
    assert refusals({"type": "array", "items": {"type": "array"}}) == [
        "$: an array of arrays"]
    assert refusals({"type": "integer", "enum": [1, 2]}) == [
        "$: 'enum' (an enumeration is a oneOf of numeric consts)"]
    assert refusals({"type": "integer", "oneOf": [{"const": 0}, {"const": "x"}]}) == [
        "$.oneOf[1]: not a numeric const"]
    assert refusals({"type": "object", "properties": {"type": {"type": "string"}}}) == []
    assert refusals({"type": "object", "properties": {"a": {"type": "null"}}}) == [
        "$.properties.a: type 'null' is not one of boolean, string, number, integer, object, "
        "array"]


def _embedded(path: Path) -> dict[str, Any]:
    """Every JSON schema of the MCAP file at ``path``, by name, read with the mcap library."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return {s.name: json.loads(s.data) for s in summary.schemas.values()
            if s.encoding == "jsonschema"}


def _sim_recording(path: Path) -> Path:
    """A real simulator run through the writer process: frames, views, scene, decisions."""
    from pshal.controllers.transport import make_transport
    from pshal.sim_backend.world import SimBackend

    backend, recorder = record_backend(SimBackend.from_file(None, seed=3), path, {"seed": 3})
    beacons = [{"name": b.name, "id": b.id, "x": b.x, "y": b.y} for b in backend.inner.beacons]
    controllers = [make_transport(r, g, {"beacons": beacons})
                   for r, g in zip(backend.robots, robot_rngs(3, 5), strict=True)]
    for controller in controllers:
        attach_decision_sink(controller, recorder)
    with running(backend):
        recorder.log_text("started")
        LockstepRunner(backend, controllers).run(max_ticks=30)
    return path


def _fake_recording(path: Path) -> Path:
    """Every wrapped device of the fake world (comms, motor power, odometry commands too)."""
    world = FakeWorld(2, seed=3)
    backend, _ = record_backend(world, path, {"seed": 3}, complete=True, writer="inline")
    controllers = [make_fake_wanderer(r, g, {}) for r, g in zip(backend.robots,
                                                                 robot_rngs(3, 2), strict=True)]
    with running(backend):
        backend.robots[0].position2d().set_motor_power(True)
        backend.robots[0].position2d().set_odometry(Pose2d(0.0, 0.0, 0.0))
        LockstepRunner(backend, controllers).run(max_ticks=12)
    return path


@pytest.mark.parametrize("record", [_sim_recording, _fake_recording])
def test_every_schema_of_a_real_recording_loads_in_the_viewers(
        tmp_path: Path, record: Any) -> None:
    schemas = _embedded(record(tmp_path / "run.mcap"))
    assert len(schemas) >= 6
    assert {name: refusals(schema) for name, schema in schemas.items()} == {
        name: [] for name in schemas}


def test_every_schema_pshal_can_write_loads_in_the_viewers() -> None:
    names = list(logschema.PSHAL_SCHEMAS) + list(logschema.FOXGLOVE_SCHEMAS)
    schemas = {name: json.loads(logschema.schema_record(name)[2]) for name in names}
    assert {name: refusals(schema) for name, schema in schemas.items()} == {
        name: [] for name in schemas}


if __name__ == "__main__":   # check the schemas of any log: python test_viewer_schemas.py X
    for name, schema in _embedded(Path(sys.argv[1])).items():
        print(name, "; ".join(refusals(schema)) or "loads")
