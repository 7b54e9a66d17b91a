# A compact plant for the end-to-end test on the emulated Mega image (tests/e2e/test_avr_run.py):
# the structure of default.yaml with one AGV, the three stations one layer needs close
# together, short dock lanes and short operation times, so that a whole layer takes a
# couple of minutes of plant time (each emulated second costs real CPU under simavr).
# Lengths in mm, angles in degrees, times in seconds.
name: avr-test
floor: {x_min: -1100, x_max: 1100, y_min: -1100, y_max: 1100}

limits:
  speed_mm_s: 200
  accel_mm_s2: 200
  turn_rate_deg_s: 90
  footprint_mm: 330
  safety_margin_mm: 130

lane_defaults: {lane_mm: 250, tape_offset_mm: 160, tape_width_mm: 19}

stations:
  - name: storage
    type: storage
    approach: [-450, 0, 180]
    capacity: 2
    times: {pickup: 2, pickup_docked: 1, dropoff: 2}
  - name: mixer
    type: mixing
    approach: [450, 0, 0]
    times: {lower: 1, dose: 1, mix: 2, raise: 1}
  - name: fill_rb
    type: filling
    colours: [red, blue]
    approach: [0, 450, 90]
    times: {per_100ml: 2, settle: 1}

hardening_s: 1

agvs:
  - {name: agv1, robot_id: 1, model: create1, uri: "sim://agv1", start: [0, -300, 0]}

battery: {capacity_mah: 3500, exchange_below_pct: 30, moving_ma: 1500, idle_ma: 400}

planning: {travel_slack: 1.5, travel_extra_s: 2, clear_s: 3, dock_speed_mm_s: 100, exchange_s: 30}

obstacles: []
camera: sim
stations_driver: sim
