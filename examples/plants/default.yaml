# The default plant: the miniature pipeless plant at TU Dortmund as its 2018 (ROS) version
# laid it out. Plant frame: origin at the plant centre, x right, y up, heading
# counter-clockwise from +x. Lengths in mm, angles in degrees, times in seconds.
#
# `pipeless run` with no --plant uses this file on the simulated plant. To drive the real
# plant start from examples/plants/lab-hardware.yaml (the same layout with each AGV's link
# URI, the camera source and calibration, and the PLC's address and framing).
name: tu-dortmund-2018
floor: {x_min: -1600, x_max: 1600, y_min: -2000, y_max: 2000}

limits:
  speed_mm_s: 200          # faster spills the vessel (Garza et al., Advanced AGV Drive Control in a
                           # Pipeless Plant, group project report, TU Dortmund, April 2015, §3.6)
  accel_mm_s2: 200
  turn_rate_deg_s: 90
  footprint_mm: 330        # Create diameter
  safety_margin_mm: 130    # the 2018 router's safety distance

# Every dock lane: the AGV stops at `approach` (heading into the lane), hands over to the
# firmware, which follows the two tape lines with its cliff sensors for `lane_mm` until the
# bumper touches the end stop.
lane_defaults: {lane_mm: 450, tape_offset_mm: 160, tape_width_mm: 19}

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
  - name: charger2
    type: charging
    approach: [-1000, 1300, 180]

# Hardening happens off-station, in storage, after the vessel is put back.
hardening_s: 60

# `park` (optional, planning): where an AGV waits between layers; default its start pose.
# The start poses sit in front of storage, where every layer begins, so idle AGVs park
# in bays beside storage and in the south-east corner, out of the main traffic. An AGV that
# gets no work (`--agvs 1`, a small recipe) drives to its park pose at the start.
# `movable: false` marks a robot that may not be moved (under repair): it gets no work and
# every route goes around it where it stands.
agvs:
  - {name: agv1, robot_id: 1, model: create1, uri: "sim://agv1", start: [-200, -500, 0], park: [1150, -1450, 90]}
  - {name: agv2, robot_id: 2, model: create1, uri: "sim://agv2", start: [-200, 0, 0], park: [-1400, -650, 90]}
  - {name: agv3, robot_id: 3, model: create1, uri: "sim://agv3", start: [-200, 500, 0], park: [-1400, 650, -90]}
  - {name: agv4, robot_id: 4, model: create1, uri: "sim://agv4", start_docked: charger1, spare: true}

# Planning estimate of the drain: moving (transits, docking) and standing currents, mA;
# an AGV may also give its charge at the start of a plan as agvs[].battery_pct.
battery: {capacity_mah: 3500, exchange_below_pct: 30, moving_ma: 1500, idle_ma: 400}

# Planning parameters (all optional; defaults shown). A scheduled transit lasts
# travel_slack × its drive time + travel_extra_s, so the router can wait for others; a
# station is free for its next AGV clear_s after the previous one undocked.
planning: {travel_slack: 1.5, travel_extra_s: 6, clear_s: 15, dock_speed_mm_s: 100, exchange_s: 30}

obstacles: []             # rectangles {x_min, x_max, y_min, y_max} the router keeps out of

camera: sim               # or a calibration file, e.g. calibration/camera.yaml
stations_driver: sim      # or {type: plc-tcp, host: 192.168.1.10, port: 8000}
