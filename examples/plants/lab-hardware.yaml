# The real plant: copy this file and edit the marked lines for your lab.
#
#   pipeless run examples/recipes/demo.yaml --plant my-lab.yaml
#
# drives the real AGVs, camera and PLC through the same executor as the simulator, on the
# wall clock. Before anything moves, `pipeless run` checks the PLC answers, the camera
# delivers a frame of the calibrated size and every AGV's firmware answers the handshake;
# a missing resource stops the run with the resource and the line of this file that names
# it. Ctrl-C stops the robots and leaves a journal: `pipeless run --resume JOURNAL`.
#
# Try the whole path without hardware: examples/plants/loopback.yaml + `pipeless sim serve`.
# Geometry is default.yaml's (TU Dortmund 2018 layout). Plant frame: origin at the plant
# centre, x right, y up, heading CCW from +x. Lengths in mm, angles in degrees, times in s.
name: lab-plant
floor: {x_min: -1600, x_max: 1600, y_min: -2000, y_max: 2000}

limits:
  speed_mm_s: 200          # faster spills the vessel (Garza et al., Advanced AGV Drive Control in a
                           # Pipeless Plant, group project report, TU Dortmund, April 2015, §3.6)
  accel_mm_s2: 200
  turn_rate_deg_s: 90
  footprint_mm: 330        # Create diameter
  safety_margin_mm: 130

lane_defaults: {lane_mm: 450, tape_offset_mm: 160, tape_width_mm: 19}

# EDIT: measure each dock lane's approach pose (where the AGV stops, heading into the lane)
# in the camera's plant frame, e.g. with `pipeless locate` on an AGV placed there.
stations:
  - name: storage
    type: storage
    approach: [-760, 0, 180]
    capacity: 6
    times: {pickup: 8, pickup_docked: 4, dropoff: 8}
  - name: mixer
    type: mixing
    approach: [930, 20, 0]
    times: {lower: 4, dose: 6, mix: 20, raise: 4}
  - name: fill_by
    type: filling
    colours: [black, yellow]
    approach: [20, -1240, -90]
    times: {per_100ml: 10, settle: 2}
  - name: fill_rb
    type: filling
    colours: [red, blue]
    approach: [-30, 1280, 90]
    times: {per_100ml: 10, settle: 2}
  - name: charger1
    type: charging
    approach: [-1000, -1300, 180]

hardening_s: 60

# EDIT: one line per robot. `uri` is how the host reaches its Mega:
#   serial:///dev/ttyUSB0?baud=57600        XBee (or a USB cable) on a local serial port;
#                                           /dev/serial/by-id/… names survive re-plugging
#   serial://socket://10.0.0.31:4001        a serial-to-Ethernet bridge (raw TCP)
#   serial://rfc2217://10.0.0.31:4001       the same with RFC 2217 (telnet COM port)
#   udp://192.168.1.101:3202?local=3202     an XBee Wi-Fi module (local: our listen port)
# robot_id is the LED marker pattern on the robot's lid (1–4); `start` is where it stands
# when the run starts (the camera corrects small errors; start_docked: STATION if docked).
agvs:
  - {name: agv1, robot_id: 1, model: create1, uri: "serial:///dev/ttyUSB0?baud=57600", start: [-200, -500, 0], park: [1150, -1450, 90]}
  - {name: agv2, robot_id: 2, model: create1, uri: "serial:///dev/ttyUSB1?baud=57600", start: [-200, 0, 0], park: [-1400, -650, 90]}
  - {name: agv3, robot_id: 3, model: create1, uri: "udp://192.168.1.103:3202?local=3202", start: [-200, 500, 0], park: [-1400, 650, -90]}
  - {name: agv4, robot_id: 4, model: create2, uri: "serial:///dev/ttyUSB2?baud=57600", start_docked: charger1, spare: true}

battery: {capacity_mah: 3500, exchange_below_pct: 30, moving_ma: 1500, idle_ma: 400}

planning: {travel_slack: 1.5, travel_extra_s: 6, clear_s: 15, dock_speed_mm_s: 100, exchange_s: 30}

obstacles: []             # EDIT: rectangles {x_min, x_max, y_min, y_max} to keep out of

# EDIT: the ceiling camera. `source` is anything OpenCV or an IP camera offers:
#   0 or /dev/video0                  a USB (V4L2) camera
#   http://HOST:PORT/PATH             an MJPEG-over-HTTP IP camera (read without blocking)
#   rtsp://HOST/stream                an RTSP camera (through OpenCV/FFmpeg)
# `calibration` is the camera model `pipeless calibrate` writes (intrinsics + floor pose;
# its image size must match the camera's frames). latency_s: exposure → frame at the host.
camera:
  source: /dev/video0
  calibration: calibration/camera.yaml
  latency_s: 0.12

# EDIT: the plant PLC (as in the plant's 2018 ROS version: one TCP connection per device command, port 8000). The
# byte layout is configurable because the 2018 code's was buggy; check it against the PLC
# program. positions: motor positions in PLC units (defaults in stations/sequence.py).
# `stations_driver: sim` instead runs the station operations on their nominal times only:
# robots and camera for real, no PLC (a first dry run in a new lab).
stations_driver:
  type: plc-tcp
  host: 192.168.1.10
  port: 8000
  io_timeout_s: 1.0
  status_period_s: 0.2
  retries: 2
  framing: {kind: binary, request: ">BBHH", reply: ">BB"}
  positions: {mixer_up: 0, mixer_down: 100, storage_up: 0, storage_down: 100, storage_agv: 0, storage_slot_pitch: 100}
