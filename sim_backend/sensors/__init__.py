"""Sensor kernels of the simulator: every robot in one pass, no pymunk, no world object.

These functions build a :class:`Scene` (:func:`build_scene`) and scan it
(:func:`laser_scans`, :func:`blobfinder_scans`, :func:`fiducial_scans`); all of them rest on
:func:`cast_rays` / :func:`cast_fan`. The world calls them without numba; with numba it calls
compiled per-tick wrappers of the same arithmetic on preallocated buffers
(:mod:`sim_backend.sensing`), which read exactly the same. The ray kernels are compiled with
numba when it is installed (about 20 µs per robot per tick for scene + laser + blobfinder +
fiducial), and plain numpy otherwise (same readings, about 10× slower); call :func:`warm_up`
once at start-up to compile them before the first tick.
"""

from pshal.sim_backend.sensors._compiled import warm_up
from pshal.sim_backend.sensors.blobfinder import BlobfinderSpec, blobfinder_scans
from pshal.sim_backend.sensors.fiducial import FiducialSpec, fiducial_scans
from pshal.sim_backend.sensors.laser import LaserSpec, laser_scans
from pshal.sim_backend.sensors.raycast import cast_fan, cast_rays
from pshal.sim_backend.sensors.scene import (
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
