"""Player's interfaces, one module each: the data a device produces and what a controller may
call on it. Field names follow Player's ``.def`` files; units are SI (m, rad, s)."""

from pshal.hal.interfaces.blobfinder import Blob, Blobfinder, BlobfinderData
from pshal.hal.interfaces.comms import Comms, CommsMessage
from pshal.hal.interfaces.fiducial import Fiducial, FiducialData, FiducialItem
from pshal.hal.interfaces.groundtruth import GroundTruth, GroundTruthData
from pshal.hal.interfaces.laser import Laser, LaserData
from pshal.hal.interfaces.position2d import Position2d, Position2dData, Position2dGeometry

#: Interface name → Player interface code (``libplayerinterface/interfaces/NNN_name.def``).
#: comms has no Player interface; it travels as ``opaque`` (51) on a Player wire.
INTERFACE_CODES: dict[str, int] = {
    "position2d": 4,
    "laser": 6,
    "blobfinder": 7,
    "fiducial": 10,
    "gps": 13,
    "comms": 51,
}

__all__ = [
    "INTERFACE_CODES",
    "Blob",
    "Blobfinder",
    "BlobfinderData",
    "Comms",
    "CommsMessage",
    "Fiducial",
    "FiducialData",
    "FiducialItem",
    "GroundTruth",
    "GroundTruthData",
    "Laser",
    "LaserData",
    "Position2d",
    "Position2dData",
    "Position2dGeometry",
]
