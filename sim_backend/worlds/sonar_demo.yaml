# The paper's arena (default.yaml) with five Pioneer 2DX robots that also carry what a real
# Pioneer has besides the laser: the sonar ring, the bumper rings and a battery. These devices
# are opt-in on the robot type; the default world leaves them off, so its runs are unchanged.
# Stage's units: metres, angles in degrees. The arena is centred on the origin.
name: sonar_demo
interval_sim: 100          # ms per tick
physics_substeps: 2        # pymunk steps per tick

arena:
  size: [8, 6]             # x length × y width, m

beacons:
  - {name: source, id: 1, pose: [-3.4, 0.0], size: 0.15, reflect: 1}
  - {name: sink,   id: 2, pose: [3.4, 0.0],  size: 0.15, reflect: 1}

pioneer2dx:
  size: [0.44, 0.38]       # m
  origin_x: -0.04          # footprint centre behind the axle, m
  mass: 23.0               # kg
  max_speed: 0.5           # m/s
  max_turn: 90             # deg/s
  color_left: red
  color_right: green
  color_rear: yellow
  color_front: null
  sonar:                   # sonar:0, Player interface 5
    poses: p2dx            # ARIA's 16 p2dx transducers (or a list of [x, y, yaw_deg])
    range_max: 5.0         # m
    rays: 3                # rays per transducer, the nearest echo is the reading
    beam: 15               # deg, the cone the rays spread over
  bumper: true             # bumper:0: 5 front + 5 rear segments on the footprint's outline
  power:                   # power:0
    volts: 12.6            # V at the start (fully charged)
    discharge: 0.5         # V lost per simulated hour (never charging)

robots:
  - {name: r0, pose: [-2.0, -1.5, 0]}
  - {name: r1, pose: [-1.0, 1.5, 0]}
  - {name: r2, pose: [0.0, -1.5, 180]}
  - {name: r3, pose: [1.0, 1.5, 180]}
  - {name: r4, pose: [2.0, -1.5, 90]}

laser:
  samples: 361
  fov: 180                 # deg
  range_max: 8.0           # m

blobfinder:
  image: [80, 60]
  fov: 60
  range_max: 12.0
  colors: [red, green, yellow]

fiducial:
  range_max: 8.0
  range_max_id: 5.0
  fov: 180
