# The lab's three Pioneer 2DX, run from a base station: each robot's serial ports reach the
# station through a ser2net bridge on the robot's own computer (socket://HOST:PORT, opened by
# pyserial's serial_for_url), its ACTS server listens on that computer too.
#
#   pshal run --robot drivers/robots/lab-fleet.yaml --controller wander --duration 60
#
# Every robot is pioneer2dx.yaml (a path relative to this file) with what differs per robot:
# its name, where its devices are, where it stands. docs/robot-files.md explains every key and
# which layer wins: the robot file, then this file's top level, then the entry, then the
# command line (--options, --set, --rate).

# The arena every robot's controller knows: the paper's 8 × 6 m, source and sink beacons.
arena:
  size: [8, 6]
  beacons:
    - {name: source, id: 1, x: -3.4, y: 0.0}
    - {name: sink,   id: 2, x: 3.4,  y: 0.0}

rate_hz: 10               # every robot's controller rate (pioneer2dx.yaml says 10 too)

robots:
  # Ids are the places in the list (0, 1, 2); each robot's random stream is derived from the
  # run's --seed for its place unless it says seed:.
  - file: pioneer2dx.yaml
    name: pioneer1
    pose: [-2.0, -1.5, 0]           # x, y (m), yaw (deg): the built-in world's r0
    devices:
      position2d:0: {port: "socket://pioneer1.lab:4001"}
      laser:0:      {port: "socket://pioneer1.lab:4002", baud: 9600}   # a raw bridge stays at 9600
      blobfinder:0: {host: pioneer1.lab}
  - file: pioneer2dx.yaml
    name: pioneer2
    pose: [-1.0, 1.5, 0]            # r1
    devices:
      position2d:0: {port: "socket://pioneer2.lab:4001"}
      laser:0:      {port: "socket://pioneer2.lab:4002", baud: 9600}
      blobfinder:0: {host: pioneer2.lab}
  - file: pioneer2dx.yaml
    name: pioneer3
    pose: [0.0, -1.5, 180]          # r2
    seed: 3                         # a stream of its own, whatever --seed says
    devices:
      position2d:0: {port: "socket://pioneer3.lab:4001"}
      laser:0:      {port: "socket://pioneer3.lab:4002", baud: 9600}
      blobfinder:0: {host: pioneer3.lab}

# For the commands still to come, read and checked now (pshal run says it does not use them):
# the fleet bus, whose key is never written here — a file of its own or an environment
# variable — and the Player server's ports.
bus:
  radius_m: 2.0                     # comms reach, as in the paper
  key_env: PSHAL_FLEET_KEY
serve:
  port: 6665                        # pioneer1 on 6665, pioneer2 on 6666, pioneer3 on 6667
