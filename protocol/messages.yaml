# The pipeless host <-> AGV wire protocol: the single source of truth.
#
# The Python codec (host/pipeless/protocol) reads this file at import time; the C codec
# (firmware/src/protocol_gen.[ch]) is generated from it by protocol/gen_c.py and committed.
# protocol/SPEC.md explains framing, versioning and every message in prose.
#
# Rules for changing this file:
#  * A minor version bump may only APPEND fields at the end of a payload or add messages,
#    params, events and error codes. Old receivers ignore trailing bytes; new receivers
#    read missing trailing fields as zero. An appended field carries `since: "1.N"` (the
#    minor version that added it): fields without `since` are the message's base layout
#    and a shorter payload is a length error; `since` fields are optional and read as
#    zero (strings empty) when the payload ends before them.
#  * Anything else (reordering, removing, changing a type) is a major version bump.
#  * HELLO and INFO are frozen: their first fields never change, so that a peer with a
#    different major version can still be told what it is talking to.
#
# Integer fields only; the unit is part of the field name (mm, mm_s, mrad, ms, mv, ma, mah).

protocol:
  name: pipeless
  version: {major: 2, minor: 0}
  byte_order: little          # all multi-byte fields little-endian (OI itself is big-endian)
  # A frame on the wire: COBS(header | payload | trailer | crc16) followed by one 0x00.
  header:
    - {name: version, type: u8, doc: "high nibble major, low nibble minor"}
    - {name: msg_id, type: u8}
    - {name: seq, type: u8, doc: "sender's sequence number, wraps at 256"}
  # The link trailer (since 2.0): which session the frame belongs to, and its signature.
  # Read from the end of the frame, so the header keeps its place in every version.
  trailer:
    - {name: signature, size: 13, when: "flags bit 0", doc: "link_id u8, timestamp u48, mac 6 bytes"}
    - {name: session, type: u16, doc: "session id from INFO; 0 = no session (BOOT, HELLO)"}
    - {name: flags, type: u8, doc: "bit 0 SIGNED; other bits 0"}
  trailer_len: 3              # session + flags
  signature_len: 13           # link_id 1 + timestamp 6 + mac 6, when SIGNED
  crc: {name: CRC-16/CCITT-FALSE, poly: 0x1021, init: 0xFFFF, byte_order: little, covers: header+payload+trailer}
  max_payload: 96             # bytes; longer payloads are rejected before anything else
  max_frame: 117              # header 3 + payload 96 + trailer 16 + crc 2 (decoded, before COBS)
  # On the wire at most max_frame + 1 COBS bytes + the 0x00 delimiter = 119 bytes.

types:
  u8:  {size: 1, signed: false}
  i8:  {size: 1, signed: true}
  u16: {size: 2, signed: false}
  i16: {size: 2, signed: true}
  u32: {size: 4, signed: false}
  i32: {size: 4, signed: true}
  str: {doc: "u8 length then that many bytes of UTF-8; max length given per field"}

enums:
  oi_model:
    1: {name: CREATE1, doc: "iRobot Create (OI v2), 57600 baud, distance/angle packets 19/20"}
    2: {name: CREATE2, doc: "iRobot Create 2 (Roomba 600 OI), 115200 baud, encoder counts 43/44"}
  capability:   # bit numbers in INFO.capabilities
    0: {name: CLOSED_LOOP_MOVE}
    1: {name: LINE_DOCKING}
    2: {name: ENCODER_COUNTS, doc: "odometry from packets 43/44 (Create 2)"}
    3: {name: POSE_INTEGRATION}
    4: {name: BATTERY}
  error:        # NACK.error
    1: {name: BAD_PAYLOAD, doc: "payload too short or a field out of its range"}
    2: {name: UNKNOWN_MESSAGE, doc: "message id not known to this firmware"}
    3: {name: BUSY, doc: "another motion is in progress; send STOP first"}
    4: {name: BAD_PARAM, doc: "unknown parameter id"}
    5: {name: OUT_OF_RANGE, doc: "parameter value outside its limits"}
    6: {name: BAD_STATE, doc: "command not allowed in the current state (e.g. undock while not docked)"}
    7: {name: OI_NOT_READY, doc: "the Create is not answering or not in Safe/Full mode"}
    8: {name: VERSION_MISMATCH, doc: "frame carried a different major version"}
    9: {name: WHEEL_DROP, doc: "refused: a wheel is dropped"}
    10: {name: NO_SESSION, doc: "no session open (the firmware restarted?): send HELLO"}
    11: {name: OLD_SESSION, doc: "frame of another session than the one the last HELLO opened; not executed"}
    12: {name: UNSIGNED, doc: "the robot has a key: this frame must be signed; not executed"}
    13: {name: BAD_SIGNATURE, doc: "signature does not verify under the robot's key (or wrong link id); not executed"}
    14: {name: REPLAYED, doc: "signed, but its timestamp is not newer than the last accepted (a recording?); not executed"}
  event:        # EVENT.code
    1: {name: MOVE_DONE, doc: "detail = distance travelled in mm"}
    2: {name: TURN_DONE, doc: "detail = angle turned in mrad"}
    3: {name: DOCKED, doc: "bumper pressed at the end of a dock lane; detail = mm driven"}
    4: {name: DOCK_FAILED, doc: "detail = dock_fail reason"}
    5: {name: UNDOCKED, doc: "detail = mm reversed"}
    6: {name: BUMP, doc: "unexpected bumper contact stopped the wheels; detail = packet 7 bits"}
    7: {name: WHEEL_DROP, doc: "a wheel dropped; everything stopped; detail = packet 7 bits"}
    8: {name: BATTERY_LOW, doc: "state of charge fell below the threshold; detail = percent"}
    9: {name: WATCHDOG_STOP, doc: "no valid host frame for the watchdog time while moving; detail = ms since last"}
    10: {name: OI_FAULT, doc: "the Create stopped answering or answered implausibly; detail = error count"}
    11: {name: MODE_CHANGE, doc: "the Create left the mode the firmware set; detail = new OI mode"}
    12: {name: STOPPED, doc: "motion stopped by a STOP command; detail = state that was stopped"}
    13: {name: BOOT, doc: "firmware started; detail = reset cause"}
    14: {name: DRIVE_EXPIRED, doc: "a DRIVE ran out (no new DRIVE within its expiry); wheels stopped; detail = ms since that DRIVE"}
  dock_fail:
    1: {name: TIMEOUT}
    2: {name: MAX_DISTANCE}
    3: {name: LOST_LINE}
    4: {name: WHEEL_DROP}
    5: {name: STOPPED}
  fw_state:
    0: {name: INIT, doc: "waiting for the Create to answer"}
    1: {name: IDLE}
    2: {name: DRIVE, doc: "open-loop wheel velocities from the host"}
    3: {name: MOVE}
    4: {name: TURN}
    5: {name: DOCKING}
    6: {name: DOCKED}
    7: {name: UNDOCKING}
    8: {name: FAULT, doc: "wheel drop or OI failure; needs STOP to clear"}
  param:        # SET_PARAM / GET_PARAM ids; value is i32 in the stated unit
    1: {name: POLL_PERIOD_MS, default: 200, min: 15, max: 2000}
    2: {name: WATCHDOG_MS, default: 250, min: 100, max: 10000, doc: "link watchdog while moving; hosts send a frame every 40 ms then (a false trip needs ~5 lost in a row)"}
    3: {name: CLIFF_THRESHOLD, default: 600, min: 0, max: 4095, doc: "cliff signal below this = tape"}
    4: {name: DOCK_SPEED_MM_S, default: 100, min: 20, max: 300}
    5: {name: BATTERY_LOW_PCT, default: 30, min: 0, max: 100}
    6: {name: WHEELBASE_UM, default: 258000, min: 150000, max: 400000, doc: "micrometres"}
    7: {name: SPEED_CAP_MM_S, default: 200, min: 10, max: 500}
    8: {name: DOCK_TIMEOUT_MS, default: 15000, min: 1000, max: 60000}
    9: {name: DOCK_MAX_MM, default: 800, min: 100, max: 3000}
    10: {name: DOCK_POLL_MS, default: 30, min: 15, max: 200}
    11: {name: UNDOCK_MM, default: 500, min: 50, max: 2000}
    12: {name: ACCEL_MM_S2, default: 200, min: 10, max: 2000, doc: "default acceleration limit"}
    13: {name: ODOM_SCALE_PPM, default: 1000000, min: 800000, max: 1200000, doc: "ground mm per wheel (encoder) mm, parts per million; calibrate with one slow measured move"}
    14: {name: ODOM_SLIP_PPM, default: 0, min: 0, max: 200000, doc: "traction slip at 200 mm/s wheel speed, ppm of the distance; grows as (v - onset)^2 above the firmware's onset (pl_wheel.h); calibrate with one fast measured move"}
    15: {name: ODOM_REVERSE_PPM, default: 1000000, min: 800000, max: 1200000, doc: "extra ground factor of a wheel turning backwards, ppm; calibrate with one slow measured backward move"}

messages:
  - name: HELLO
    id: 0x01
    dir: host_to_agv
    doc: "Opens a session. Answered by INFO whatever the versions. Frozen layout: fields are only appended."
    fields:
      - {name: host_major, type: u8}
      - {name: host_minor, type: u8}
      - {name: host_nonce, type: u32, doc: "fresh random number per session; a repeated HELLO with the same nonce gets the same session"}
  - name: INFO
    id: 0x02
    dir: agv_to_host
    doc: "Answer to HELLO, and the answer to any frame of another major version. Frozen layout: fields are only appended."
    fields:
      - {name: proto_major, type: u8}
      - {name: proto_minor, type: u8}
      - {name: fw_major, type: u8}
      - {name: fw_minor, type: u8}
      - {name: fw_patch, type: u8}
      - {name: robot_id, type: u8}
      - {name: oi_model, type: u8, enum: oi_model}
      - {name: capabilities, type: u16, doc: "bit set of enum capability"}
      - {name: session_id, type: u16, doc: "the session this HELLO opened (random, never 0, never the previous one)"}
      - {name: keyed, type: u8, doc: "1 = a signing key is set: unsigned motion, docking and SET_PARAM frames are refused"}
  - name: ACK
    id: 0x03
    dir: agv_to_host
    doc: "Command accepted (or already executed: a retry with the same seq is acked again, not re-run)."
    fields:
      - {name: ack_seq, type: u8}
      - {name: ack_id, type: u8}
  - name: NACK
    id: 0x04
    dir: agv_to_host
    fields:
      - {name: ack_seq, type: u8}
      - {name: ack_id, type: u8}
      - {name: error, type: u8, enum: error}
  - name: LOG
    id: 0x05
    dir: agv_to_host
    fields:
      - {name: level, type: u8, doc: "0 debug, 1 info, 2 warning, 3 error"}
      - {name: text, type: str, max_len: 80}
  - name: PING
    id: 0x06
    dir: host_to_agv
    doc: "Keeps the link watchdog fed; acked, so the host measures round-trip time."
    fields: []
  - name: DRIVE
    id: 0x10
    dir: host_to_agv
    doc: "Open-loop wheel velocities, clamped to the speed cap; they stop when the DRIVE expires (EVENT DRIVE_EXPIRED) unless a new DRIVE renews them."
    fields:
      - {name: left_mm_s, type: i16}
      - {name: right_mm_s, type: i16}
      - {name: expiry_ms, type: u16, doc: "the wheels stop this long after the frame arrived; 0 = WATCHDOG_MS"}
  - name: STOP
    id: 0x11
    dir: host_to_agv
    doc: "Stops any motion at once and clears FAULT."
    fields: []
  - name: MOVE
    id: 0x12
    dir: host_to_agv
    doc: "Closed-loop straight move on the robot's own odometry; ends with EVENT MOVE_DONE."
    fields:
      - {name: distance_mm, type: i32, doc: "negative = backwards"}
      - {name: speed_mm_s, type: u16}
      - {name: accel_mm_s2, type: u16, doc: "0 = param ACCEL_MM_S2"}
  - name: TURN
    id: 0x13
    dir: host_to_agv
    doc: "Closed-loop turn in place; positive = counter-clockwise; ends with EVENT TURN_DONE."
    fields:
      - {name: angle_mrad, type: i32}
      - {name: speed_mm_s, type: u16, doc: "wheel speed"}
      - {name: accel_mm_s2, type: u16, doc: "0 = param ACCEL_MM_S2"}
  - name: DOCK
    id: 0x14
    dir: host_to_agv
    doc: "Line-following dock from the approach pose; ends with EVENT DOCKED or DOCK_FAILED."
    fields:
      - {name: speed_mm_s, type: u16, doc: "0 = param DOCK_SPEED_MM_S"}
      - {name: max_distance_mm, type: u16, doc: "0 = param DOCK_MAX_MM"}
      - {name: timeout_ms, type: u16, doc: "0 = param DOCK_TIMEOUT_MS"}
  - name: UNDOCK
    id: 0x15
    dir: host_to_agv
    doc: "Reverse out of a dock; ends with EVENT UNDOCKED."
    fields:
      - {name: distance_mm, type: u16, doc: "0 = param UNDOCK_MM"}
      - {name: speed_mm_s, type: u16, doc: "0 = param DOCK_SPEED_MM_S"}
  - name: SET_PARAM
    id: 0x16
    dir: host_to_agv
    doc: "Answered by ACK and a PARAM with the value now in force, or NACK."
    fields:
      - {name: param, type: u8, enum: param}
      - {name: value, type: i32}
  - name: GET_PARAM
    id: 0x17
    dir: host_to_agv
    fields:
      - {name: param, type: u8, enum: param}
  - name: PARAM
    id: 0x18
    dir: agv_to_host
    fields:
      - {name: param, type: u8, enum: param}
      - {name: value, type: i32}
  - name: SET_POSE
    id: 0x19
    dir: host_to_agv
    doc: "Sets the on-robot integrated pose (e.g. to a camera fix)."
    fields:
      - {name: x_mm, type: i16}
      - {name: y_mm, type: i16}
      - {name: heading_mrad, type: i16}
  - name: TELEMETRY
    id: 0x20
    dir: agv_to_host
    doc: "Sent once per OI poll."
    fields:
      - {name: t_ms, type: u32, doc: "firmware time"}
      - {name: distance_mm, type: i32, doc: "accumulated since boot"}
      - {name: angle_mrad, type: i32, doc: "accumulated heading change since boot, unwrapped"}
      - {name: x_mm, type: i16, doc: "on-robot integrated pose"}
      - {name: y_mm, type: i16}
      - {name: heading_mrad, type: i16, doc: "wrapped to [-pi, pi)"}
      - {name: battery_mv, type: u16}
      - {name: current_ma, type: i16, doc: "negative = discharging"}
      - {name: charge_mah, type: u16}
      - {name: capacity_mah, type: u16}
      - {name: temperature_c, type: i8}
      - {name: charging_state, type: u8, doc: "OI packet 21"}
      - {name: bumps_drops, type: u8, doc: "OI packet 7 bits"}
      - {name: cliff_left, type: u16}
      - {name: cliff_front_left, type: u16}
      - {name: cliff_front_right, type: u16}
      - {name: cliff_right, type: u16}
      - {name: oi_mode, type: u8, doc: "OI packet 35"}
      - {name: fw_state, type: u8, enum: fw_state}
      - {name: bad_frames, type: u16, doc: "host frames rejected since boot"}
      - {name: oi_errors, type: u16, doc: "OI replies rejected since boot"}
  - name: EVENT
    id: 0x21
    dir: agv_to_host
    fields:
      - {name: code, type: u8, enum: event}
      - {name: ref_seq, type: u8, doc: "seq of the command this event ends, else 0"}
      - {name: detail, type: i32}
