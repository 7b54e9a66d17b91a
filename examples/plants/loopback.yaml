# A "hardware" plant whose hardware is `pipeless sim serve` on this machine: the loopback
# proof of the hardware path of `pipeless run` (tests/e2e/test_hardware_loopback.py).
#
#   terminal 1:  pipeless sim serve --plant examples/plants/loopback.yaml
#   terminal 2:  pipeless run examples/recipes/avr-one-layer.yaml --plant examples/plants/loopback.yaml
#
# sim serve reads THIS file and puts a simulated stand-in wherever it names hardware: the
# AGV (real firmware on a simulated Create) behind a TCP serial bridge, the PLC simulator on
# the PLC's address, and the ceiling camera as an MJPEG-over-HTTP stream rendered through
# the calibration below. `pipeless run` then talks to them exactly as to the real plant, in
# real time. The layout is avr-test.yaml's, compacted (short lanes and operation times,
# no travel slack) so that one layer takes about two minutes.
# Lengths in mm, angles in degrees, times in seconds.
name: loopback
floor: {x_min: -1000, x_max: 1000, y_min: -1000, y_max: 1000}

limits: {speed_mm_s: 200, accel_mm_s2: 200, turn_rate_deg_s: 90, footprint_mm: 330, safety_margin_mm: 130}

lane_defaults: {lane_mm: 150, tape_offset_mm: 160, tape_width_mm: 19}

stations:
  - name: storage
    type: storage
    approach: [-450, 0, 180]
    capacity: 2
    times: {pickup: 2, pickup_docked: 1, dropoff: 2}
  - name: mixer
    type: mixing
    approach: [450, 0, 0]
    times: {lower: 1, dose: 1, mix: 1, raise: 1}
  - name: fill_rb
    type: filling
    colours: [red, blue]
    approach: [0, 450, 90]
    times: {per_100ml: 2, settle: 1}

hardening_s: 1

agvs:
  # pyserial's raw-TCP URL: the same bytes as a USB serial adapter, over a socket.
  - {name: agv1, robot_id: 1, model: create1, uri: "serial://socket://127.0.0.1:47311", start: [0, -300, 0]}

battery: {capacity_mah: 3500, exchange_below_pct: 30, moving_ma: 1500, idle_ma: 400}

planning: {travel_slack: 1.0, travel_extra_s: 0, clear_s: 3, dock_speed_mm_s: 100, exchange_s: 30}

obstacles: []

camera:
  source: http://127.0.0.1:47330/stream.mjpg
  calibration: calibration/sim-camera.yaml
  latency_s: 0.08
  rate_hz: 5

stations_driver: {type: plc-tcp, host: 127.0.0.1, port: 47320, io_timeout_s: 1.0, status_period_s: 0.1}
