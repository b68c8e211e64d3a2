"""Player's interfaces, one module each: the data a device produces, what a controller may
call on it, and (its ``SPEC``) how it is recorded, replayed and validated. Field names follow
Player's ``.def`` files; units are SI (m, rad, s).

A new interface is a new module ending in ``SPEC = InterfaceSpec(...)`` (see
:mod:`pshal.hal.interfaces.spec`) and its name in :data:`MODULES`; everything else — the
robot's accessor, the log's schemas and codecs, the recorder's wrapper, the replay device, the
HIL proxy — is built from :data:`SPECS`.
"""

from importlib import import_module

from pshal.hal.interfaces.blobfinder import Blob, Blobfinder, BlobfinderData
from pshal.hal.interfaces.bumper import (
    Bumper,
    BumperData,
    BumperDefinition,
    BumperGeometry,
)
from pshal.hal.interfaces.comms import Comms, CommsMessage
from pshal.hal.interfaces.fiducial import Fiducial, FiducialData, FiducialItem
from pshal.hal.interfaces.groundtruth import GroundTruth, GroundTruthData
from pshal.hal.interfaces.laser import Laser, LaserData
from pshal.hal.interfaces.position2d import Position2d, Position2dData, Position2dGeometry
from pshal.hal.interfaces.power import Power, PowerData
from pshal.hal.interfaces.sonar import Sonar, SonarData, SonarGeometry
from pshal.hal.interfaces.spec import Device, InterfaceSpec

#: The ONE list of interface modules, in the order robots list their accessors.
MODULES = ("position2d", "laser", "blobfinder", "fiducial", "comms", "groundtruth",
           "power", "sonar", "bumper")

#: Interface name → its spec.
SPECS: dict[str, InterfaceSpec] = {
    name: import_module(f"pshal.hal.interfaces.{name}").SPEC for name in MODULES
}

#: Interface name → Player interface code (``libplayerinterface/interfaces/NNN_name.def``);
#: comms has no Player interface and travels as ``opaque`` (51); groundtruth has none.
INTERFACE_CODES: dict[str, int] = {
    name: spec.code for name, spec in SPECS.items() if spec.code is not None
} | {"gps": 13}

__all__ = [
    "INTERFACE_CODES",
    "MODULES",
    "SPECS",
    "Blob",
    "Blobfinder",
    "BlobfinderData",
    "Bumper",
    "BumperData",
    "BumperDefinition",
    "BumperGeometry",
    "Comms",
    "CommsMessage",
    "Device",
    "Fiducial",
    "FiducialData",
    "FiducialItem",
    "GroundTruth",
    "GroundTruthData",
    "InterfaceSpec",
    "Laser",
    "LaserData",
    "Position2d",
    "Position2dData",
    "Position2dGeometry",
    "Power",
    "PowerData",
    "Sonar",
    "SonarData",
    "SonarGeometry",
]
