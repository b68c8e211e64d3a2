# Nine Pioneer 2DX in the arena of Dahl, Matarić & Sukhatme (IROS 2002): the default world
# (sim_backend/worlds/default.yaml) with the lab's nine robots, for
#
#   pshal hil docs/fleet/nine-pioneers.yaml --robots 9 --controller transport --set condition=ebe --bus
#
# Everything but the name and the robots is the default world's.
name: dahl2002-nine
interval_sim: 100          # ms per tick (Stage's default)
physics_substeps: 2        # pymunk steps per tick (see sim_backend/physics.py)

arena:
  size: [8, 6]             # x length × y width, m

beacons:                   # laser-reflective, uniquely identifiable posts
  - {name: source, id: 1, pose: [-3.4, 0.0], size: 0.15, reflect: 1}
  - {name: sink,   id: 2, pose: [3.4, 0.0],  size: 0.15, reflect: 1}

pioneer2dx:                # Stage's pioneer.inc numbers
  size: [0.44, 0.38]       # m
  origin_x: -0.04          # footprint centre behind the axle, m
  mass: 23.0               # kg
  max_speed: 0.5           # m/s
  max_turn: 90             # deg/s
  color_left: red          # the paper's markings
  color_right: green
  color_rear: yellow
  color_front: null

robots:
  - {name: r0, pose: [-2.0, -1.5, 0]}
  - {name: r1, pose: [-1.0, 1.5, 0]}
  - {name: r2, pose: [0.0, -1.5, 180]}
  - {name: r3, pose: [1.0, 1.5, 180]}
  - {name: r4, pose: [2.0, -1.5, 90]}
  - {name: r5, pose: [-2.0, 1.5, 0]}
  - {name: r6, pose: [-1.0, -1.5, 0]}
  - {name: r7, pose: [0.0, 1.5, 180]}
  - {name: r8, pose: [1.0, -1.5, 180]}

laser:                     # SICK LMS200: 180° at 0.5° (Stage's sick.inc has 180 beams)
  samples: 361
  fov: 180                 # deg
  range_max: 8.0           # m
  range_noise: 0.0         # s.d., m
  pose: [0.0, 0.0, 0]      # on the robot: x, y (m), yaw (deg)

blobfinder:                # PTZ camera + ACTS (Stage's blobfinder defaults)
  image: [80, 60]          # pixels
  fov: 60                  # deg
  pan: 0                   # deg
  range_max: 12.0          # m
  colors: [red, green, yellow]   # channels: blob id = index

fiducial:                  # beacon detector (Stage's fiducial defaults)
  range_max: 8.0           # m, seen
  range_max_id: 5.0        # m, identified
  fov: 180                 # deg

odometry:
  trans_noise: 0.01        # s.d. of the distance error after 1 m, m
  rot_noise: 0.02          # s.d. of the heading error after turning 1 rad, rad
  drift_noise: 0.0         # s.d. of the heading error after travelling 1 m, rad
  trans_bias: 0.0          # fixed scale error of distance
  rot_bias: 0.0            # fixed scale error of rotation

comms:
  radius: 2.0              # m
  inbox_size: 64           # messages kept per robot
  max_payload: 1024        # bytes
