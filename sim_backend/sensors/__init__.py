"""Sensor kernels of the simulator: every robot in one pass, no pymunk, no world object.

The world builds a :class:`Scene` each tick (:func:`build_scene`) and calls
:func:`laser_scans`, :func:`blobfinder_scans` and :func:`fiducial_scans` on it; all of them
rest on :func:`cast_rays` / :func:`cast_fan`. The ray kernels are compiled with numba when it is
installed (about 20 µs per robot per tick for scene + laser + blobfinder + fiducial), and plain
numpy otherwise (same readings, about 10× slower); call :func:`warm_up` once at start-up to compile
them before the first tick.
"""

from sim_backend.sensors._compiled import warm_up
from sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from sim_backend.sensors.laser import LaserSpec, laser_scans
from sim_backend.sensors.raycast import cast_fan, cast_rays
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
    "cast_fan",
    "cast_rays",
    "concatenate_static",
    "fiducial_scans",
    "laser_scans",
    "polyline_segments",
    "robot_segments",
    "static_geometry",
    "warm_up",
]
