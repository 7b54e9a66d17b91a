# Bench instance (`pipeless bench run`): two one-layer pieces, so two AGVs work at once and
# share the storage, the mixer and the dock lanes.
name: bench-duo
pieces:
  - name: ember
    layers:
      - {colours: [red], volume_ml: 60}
  - name: sand
    layers:
      - {colours: [yellow], volume_ml: 60}
