"""Sensor kernels of the simulator: pure numpy, every robot in one vectorised pass.

The world builds a :class:`Scene` each tick (:func:`build_scene`) and calls
:func:`laser_scans`, :func:`blobfinder_scans` and :func:`fiducial_scans` on it; all of them
rest on :func:`cast_rays`. Nothing here knows about pymunk or the world object.
"""

from sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from sim_backend.sensors.laser import LaserSpec, laser_scans
from sim_backend.sensors.raycast import cast_rays
from sim_backend.sensors.scene import (
    DEFAULT_SIDE_COLORS,
    FRONT,
    LEFT,
    REAR,
    RIGHT,
    Scene,
    StaticGeometry,
    box_segments,
    build_scene,
    concatenate_static,
    polyline_segments,
    robot_segments,
    static_geometry,
)

__all__ = [
    "DEFAULT_SIDE_COLORS",
    "FRONT",
    "LEFT",
    "REAR",
    "RIGHT",
    "BlobfinderSpec",
    "FiducialSpec",
    "LaserSpec",
    "Scene",
    "StaticGeometry",
    "blobfinder_scans",
    "box_segments",
    "build_scene",
    "cast_rays",
    "concatenate_static",
    "fiducial_scans",
    "laser_scans",
    "polyline_segments",
    "robot_segments",
    "static_geometry",
]
