"""pshal's own versions of Stage's standard include files, for when the real ones are not
installed: ``include "pioneer.inc"`` finds the file next to the world or along
``PSHAL_STAGE_PATH`` first, and only then these.

They are written from the numbers of Stage 4.3's ``worlds/*.inc`` as ``shared/STAGE.md``
§2.3 gives them (sizes, origins, masses, bounds, the SICK's and the sonar's ranges and fields
of view), in Stage's own syntax, and parsed like any other file. Where STAGE.md has no
number, pshal's own is used and said so here:

* the Pioneer 2DX sonar ring's 16 poses are ARIA's ``p2dx`` poses
  (:data:`~sim_backend.worldfile.P2DX_SONAR_POSES_MM_DEG`), which pshal's simulator already
  uses; Stage's ring differs from them by a few millimetres;
* the bodies carry no ``block``: a body is the box of its ``size`` (Stage's octagonal
  Pioneer block fits inside that box), so ``fancypioneer2dx`` is ``pioneer2dx`` and
  ``fancysicklaser`` is ``sicklaser``;
* ``pioneer3dx`` and ``amigobot`` have their size and mass but no sonar ring.
"""

from __future__ import annotations

from pshal.sim_backend.worldfile import P2DX_SONAR_POSES_MM_DEG


def _p2dx_ring(count: int = 16) -> str:
    """The first ``count`` transducers of the ring (8: the front ones), as sensors."""
    lines = [f"  p2dxsonar( pose [ {x / 1000:.3f} {y / 1000:.3f} 0 {a} ] )"
             for x, y, a in P2DX_SONAR_POSES_MM_DEG[:count]]
    return "\n".join(lines)


PIONEER_INC = f"""
# pshal's pioneer.inc (numbers of Stage 4.3's, see sim_backend/stage/builtins.py)
define pioneer_base position
(
  color "red"
  drive "diff"
  gui_nose 1
  obstacle_return 1
  ranger_return 0.5
  blob_return 1
  fiducial_return 1
  localization "gps"
  localization_origin [ 0 0 0 0 ]
  velocity_bounds [ -0.5 0.5 0 0 0 0 -90 90 ]
  acceleration_bounds [ -0.5 0.5 0 0 0 0 -90 90 ]
)

define p2dxsonar sensor
(
  size [ 0.01 0.05 0.01 ]
  range [ 0 5.0 ]
  fov 15
  samples 1
)

define p2dx_sonar ranger
(
{_p2dx_ring()}
)

define pioneer2dx_base_no_sonar pioneer_base
(
  size [ 0.44 0.38 0.22 ]
  origin [ -0.04 0 0 0 ]
  mass 23.0
  drive "diff"
)

define p2dx_sonar_front ranger
(
{_p2dx_ring(8)}
)

define pioneer2dx_base pioneer2dx_base_no_sonar
(
  p2dx_sonar( pose [ 0 0 -0.03 0 ] )
)

define pioneer2dx_base_front_sonar pioneer2dx_base_no_sonar
(
  p2dx_sonar_front( pose [ 0 0 -0.03 0 ] )
)

define pioneer2dx pioneer2dx_base ( )
define pioneer2dx_front_sonar pioneer2dx_base_front_sonar ( )
define fancypioneer2dx pioneer2dx_base ( )

define pioneer3dx pioneer_base
(
  size [ 0.511 0.4 0.22 ]
  origin [ -0.04465 0 0 0 ]
  mass 23.0
)

define pioneer3at pioneer_base
(
  size [ 0.626 0.505 0.277 ]
  mass 40.0
)

define amigobot pioneer_base
(
  size [ 0.330 0.280 0.25 ]
)
"""

SICK_INC = """
# pshal's sick.inc (the SICK LMS200 of Stage 4.3's sick.inc)
define sicksensor sensor
(
  range [ 0.0 8.0 ]
  pose [ 0 0 0.1 0 ]
  fov 180
  samples 180
  color_rgba [ 0 0 1 0.15 ]
)

define sickcommon ranger
(
  color "blue"
  size [ 0.156 0.155 0.19 ]
)

define sickbase sickcommon
(
)

define sicklaser sickbase ( sicksensor() )
define fancysicklaser sicklaser ( )
"""

HOKUYO_INC = """
# pshal's hokuyo.inc
define hokuyolaser ranger
(
  sensor( range [ 0.0 5.0 ] fov 270.0 samples 270 )
  color "blue"
  size [ 0.07 0.07 0.05 ]
)
"""

MAP_INC = """
# pshal's map.inc: Stage's floorplan and zone. Stage sets obstacle_return 0 on floorplans
# (robots pass through walls); pshal's walls block unless PSHAL_STAGE_OBSTACLE_RETURN=1.
define floorplan model
(
  color "gray30"
  boundary 1
  gui_nose 0
  gui_grid 0
  gui_move 0
  gui_outline 0
  gripper_return 0
  fiducial_return 0
  ranger_return 0.5
  obstacle_return 0
)

define zone model
(
  color "orange"
  size [ 4 4 0.01 ]
  obstacle_return 0
  ranger_return -1
  gui_move 1
)
"""

BEACONS_INC = """
# pshal's beacons.inc: a blob-coloured post and a laser-bright fiducial target
define visionbeacon model
(
  color "orange"
  size [ 0.2 0.2 0.5 ]
)

define laserbeacon model
(
  fiducial_return 1
  ranger_return 2
  size [ 0.05 0.3 0.5 ]
  color "LightBlue"
)
"""

#: Built-in include files by file name.
BUILTIN_INCLUDES: dict[str, str] = {
    "pioneer.inc": PIONEER_INC,
    "sick.inc": SICK_INC,
    "hokuyo.inc": HOKUYO_INC,
    "map.inc": MAP_INC,
    "beacons.inc": BEACONS_INC,
}
