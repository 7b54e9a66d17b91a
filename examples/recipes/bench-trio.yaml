# Bench instance (`pipeless bench run`): three one-layer pieces on three AGVs, one of them
# two-coloured (it visits both filling stations), so all AGVs are on the floor together.
name: bench-trio
pieces:
  - name: dusk
    layers:
      - {colours: [black, blue], volume_ml: 60}
  - name: coral
    layers:
      - {colours: [red], volume_ml: 50}
  - name: lemon
    layers:
      - {colours: [yellow], volume_ml: 50}
