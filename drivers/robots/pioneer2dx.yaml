# A Pioneer 2DX as the lab has it (Dahl, Matarić & Sukhatme's robots): P2OS base, SICK LMS200,
# PTZ camera tracked by ACTS, and laser beacons as the fiducial sensor.
#
#   pshal run --robot drivers/robots/pioneer2dx.yaml --controller wander --duration 60
#   pshal run --robot drivers/robots/pioneer2dx.yaml               # the transport task
#
# Ports are only opened when the run starts (configure); loading this file does no I/O.
# Every option is documented in the driver's module docstring (drivers/p2os/driver.py,
# drivers/sicklms200/driver.py, drivers/acts/driver.py, drivers/laserbeacon.py).
# docs/robot-files.md explains every key. A fleet lists this file once per robot
# (drivers/robots/lab-fleet.yaml), giving each its own name, ports and pose.
name: pioneer2dx
# id: 0                   # run alone: 0; in a fleet: the robot's place in the list
rate_hz: 10               # the controllers step 10 times a second (pshal run --rate wins)
# seed: 7                 # this robot's own random stream; default: derived from --seed
devices:
  # The base on the first serial port. No baud: the driver tries Player's order
  # (9600, 38400, 19200, 115200, 57600); P2OS ships at 9600. One link, several devices, as
  # Player's p2os: the ring's sonars, the bumpers and the battery voltage it decodes from
  # every SIP (the key is the primary address, provides the others).
  position2d:0:
    driver: p2os
    port: /dev/ttyS0
    provides: [sonar:0, bumper:0, power:0]
    max_speed: 0.5          # m/s, the world file's pioneer2dx max_speed
    max_turn: 1.5708        # rad/s (90°/s), the world file's max_turn
    watchdog_s: 0.5         # the controller stops calling → zero velocity after 0.5 s
    # That is the driver's watchdog, for a quiet controller while the link is up. With the
    # link itself gone (cable, bridge, port) nothing reaches the robot: it coasts at its last
    # velocity until its firmware watchdog stops it, 2 s after the last packet it received
    # by default (up to 1 m at max_speed). The host cannot set that one (no P2OS command
    # does); it is in the robot's FLASH: lower it with the robot's configuration tool. The
    # driver logs a warning when the link drops, and sends zero velocity and STOP in case
    # only the robot's replies were lost; it notices within sip_timeout_s (1 s).

  # The laser on the second port, switched to 38400 baud at start-up (it powers on at 9600).
  # 180° at 0.5°, millimetres (8 m range), reflector bits on for the beacons.
  laser:0:
    driver: sicklms200
    port: /dev/ttyS1
    baud: 38400
    fov_deg: 180
    resolution_deg: 0.5
    units: mm
    intensity: true
    pose: [0.0, 0.0, 0]     # on the robot: x, y (m), yaw (deg) — as the world file's laser

  # ACTS on the robot's own computer, trained on the paper's markings: channel 0 red
  # (left side), 1 green (right side), 2 yellow (rear). Blob id = channel.
  blobfinder:0:
    driver: acts
    host: localhost
    port: 5001
    version: "1.2"
    width: 160
    height: 120
    channels: [red, green, yellow]

  # Source (id 1) and sink (id 2) beacons found in the laser's reflector bits. A laser cannot
  # read an id, so they are told apart by width: the source 0.15 m as in the world file, the
  # sink a wider post — 0.30 m assumed here; measure the lab's posts and correct these. (Posts
  # of equal width, as in the simulated arena, can only be told apart by position: give
  # {id, x, y} in the odometry frame and pose: "position2d:0" — `pshal hil` does that.)
  fiducial:0:
    driver: laserbeacon
    laser: "laser:0"
    threshold: 1
    beacons:
      - {id: 1, width: 0.15}
      - {id: 2, width: 0.30}

# The arena the controllers know in advance, as the simulator tells them about its world: the
# paper's 8 × 6 m arena (centred on the origin) with the source and sink beacons where the
# built-in world has them (sim_backend/worlds/default.yaml). The ids are the fiducial ids above.
# Measure the lab's arena and posts and correct these numbers.
#
# Positions are in the arena's frame, so say where the robot stands when the run starts:
#   pose: [-2.0, -1.5, 0]   # x, y (m), yaw (deg): r0's place in the built-in world
# Its odometry then reads arena coordinates, as in the simulator. Without a pose the P2OS
# driver starts odometry at (0, 0, 0): stand the robot at the arena's centre facing the sink.
arena:
  size: [8, 6]              # m, x length × y width
  beacons:
    - {name: source, id: 1, x: -3.4, y: 0.0}
    - {name: sink,   id: 2, x: 3.4,  y: 0.0}
