"""The building blocks of the interfaces' codecs: compact exact JSON, arrays as base64 of their
little-endian bytes, the CDR header, and JSON schemas Foxglove's loader takes.

Floats are written with the shortest repr that reads back to the same double (``json`` and
``orjson`` alike), arrays never as decimal text, so every codec is exact bit for bit.
"""

from __future__ import annotations

import base64
import json
import math
import struct
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from pshal.hal.interfaces.spec import Codec, Schema

try:  # orjson is 10-20x faster than json for scans; json gives the same floats.
    import orjson as _orjson
except ImportError:  # pragma: no cover - exercised only where orjson is missing
    _orjson = None  # type: ignore[assignment]


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (bytes, bytearray)):
        return base64.b64encode(value).decode("ascii")
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    raise TypeError(f"cannot write {type(value).__name__} to a log: {value!r}")


if _orjson is not None:
    _OPTS = _orjson.OPT_SERIALIZE_NUMPY | _orjson.OPT_NON_STR_KEYS
    _orjson_dumps = _orjson.dumps

    def dumps(obj: Any) -> bytes:
        """Compact JSON bytes (orjson when installed; numpy arrays and scalars allowed)."""
        return _orjson_dumps(obj, default=_json_default, option=_OPTS)

    loads: Callable[[str | bytes], Any] = _orjson.loads
    JSON_LIBRARY = "orjson"
else:  # pragma: no cover
    def dumps(obj: Any) -> bytes:
        """Compact JSON bytes (orjson when installed; numpy arrays and scalars allowed)."""
        return json.dumps(obj, separators=(",", ":"), default=_json_default).encode()

    loads = json.loads
    JSON_LIBRARY = "json"


def b64(array: np.ndarray, dtype: str) -> str:
    """Little-endian bytes of ``array`` as ``dtype``, base64 (exact, compact)."""
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def unb64(text: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype=dtype)


def num(value: Any) -> float:
    """A float read back from JSON; ``None`` is what orjson writes for a non-finite scalar."""
    return math.nan if value is None else float(value)


def json_codec(encode: Callable[[Any], dict[str, Any]],
               decode: Callable[[Mapping[str, Any]], Any]) -> Codec:
    """The codec of a sample written as a JSON object by ``encode`` and read by ``decode``."""
    return Codec(lambda sample: dumps(encode(sample)), lambda data: decode(loads(data)))


#: The ROS 2 CDR encapsulation header (XCDR1, little endian).
CDR_ENCODING = "cdr"
CDR_LE = b"\x00\x01\x00\x00"
#: The message encoding of pshal's binary struct channels.
BINARY_ENCODING = "pshal-struct"


def check_cdr(data: bytes, layout: struct.Struct, what: str) -> None:
    if len(data) != layout.size or data[:4] != CDR_LE:
        raise ValueError(f"{what} message of {len(data)} bytes starting {bytes(data[:4])!r}: "
                         f"not the {layout.size}-byte little-endian CDR record")


def json_schema_bytes(title: str, description: str, properties: Mapping[str, Any],
                      required: tuple[str, ...] = ()) -> bytes:
    body: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": dict(properties),
    }
    if required:
        body["required"] = list(required)
    return json.dumps(body, indent=1).encode()


def json_schema(title: str, description: str, properties: Mapping[str, Any],
                required: tuple[str, ...] = ()) -> Schema:
    """A ``jsonschema`` channel schema of JSON messages."""
    return Schema(title, "jsonschema", "json",
                  json_schema_bytes(title, description, properties, required))


def ros2msg_schema(name: str, definition: bytes) -> Schema:
    """A ``ros2msg`` channel schema of CDR messages."""
    return Schema(name, "ros2msg", CDR_ENCODING, definition)


def struct_schema(name: str, layout: bytes) -> Schema:
    """A channel of pshal's binary structs, the layout stored as the schema."""
    return Schema(name, BINARY_ENCODING, BINARY_ENCODING, layout)


#: JSON schema pieces, each one Foxglove and Lichtblick load: ``type`` is one string (never a
#: union such as ["number", "null"], which their loader refuses), arrays never hold arrays.
#: A non-finite float is written as null (orjson) under a "number" type all the same.
NUMBER: dict[str, Any] = {"type": "number"}
NUM = NUMBER
INT: dict[str, Any] = {"type": "integer"}
BOOL: dict[str, Any] = {"type": "boolean"}
B64: dict[str, Any] = {"type": "string", "contentEncoding": "base64"}
