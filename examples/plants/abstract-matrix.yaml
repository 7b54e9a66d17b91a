# A plant given in abstract time units, the way the published job-shop-with-transport
# model of this pipeless plant states its instances: every duration is a whole number of
# units and `travel_times` replaces the geometry for scheduling (1 unit is read as 1 s).
# The numbers here are illustrative; copy your instance's table into the same keys.
# `home` is where an idle AGV waits. A leg given in one direction counts for both.
# Docking is folded into the station times (planning.dock_s: 0) and the hand-over margin
# is zero, so the schedule is the pure abstract model. The geometry below is the default
# plant's, so `pipeless plan` can still draw and route it, but these times are too short
# for real driving: use it with `pipeless schedule`.
name: abstract-matrix
floor: {x_min: -1600, x_max: 1600, y_min: -2000, y_max: 2000}
limits: {speed_mm_s: 200, accel_mm_s2: 200, turn_rate_deg_s: 90, footprint_mm: 330, safety_margin_mm: 130}
lane_defaults: {lane_mm: 450, tape_offset_mm: 160, tape_width_mm: 19}
planning: {dock_s: 0, clear_s: 0}

stations:
  - {name: storage, type: storage, approach: [-760, 0, 180], capacity: 6,
     times: {pickup: 2, pickup_docked: 1, dropoff: 2}}
  - {name: mixer, type: mixing, approach: [930, 20, 0], times: {mix: 6}}
  - {name: fill_by, type: filling, colours: [black, yellow], approach: [20, -1240, -90],
     times: {per_100ml: 3, settle: 1}}
  - {name: fill_rb, type: filling, colours: [red, blue], approach: [-30, 1280, 90],
     times: {per_100ml: 3, settle: 1}}

travel_times:                # units between stations (and to/from home)
  storage: {fill_by: 3, fill_rb: 3, mixer: 4, home: 1}
  fill_by: {fill_rb: 4, mixer: 3}
  fill_rb: {mixer: 3}

hardening_s: 10

agvs:
  - {name: agv1, robot_id: 1, start: [-200, -500, 0]}
  - {name: agv2, robot_id: 2, start: [-200, 0, 0]}
