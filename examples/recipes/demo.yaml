# The demo recipe: three plaster pieces, 2–3 layers each, sized for 3 AGVs on the
# default plant (examples/plants/default.yaml).  `make demo` runs it.
#
# A recipe is a list of pieces. Each piece is a vessel that gets its layers one after the
# other: for every layer an AGV picks the vessel up at storage, fills it at the filling
# station(s) that offer the layer's colours, takes it to the mixer and puts it back into
# storage, where the layer hardens (plant `hardening_s`) before the next layer can start.
#
# A layer names its colour(s) and volume:
#   colours: [red]                  one colour, `volume_ml` of it
#   colours: [black, blue]          two colours, `volume_ml` split evenly; black is at
#                                   fill_by and blue at fill_rb, so the AGV visits both
#                                   filling stations, in whichever order the scheduler picks
#   colours: {red: 60, yellow: 40}  explicit millilitres per colour (then no volume_ml)
# Colours must be offered by some filling station of the plant.
name: demo
pieces:
  - name: sunrise
    layers:
      - {colours: [yellow], volume_ml: 100}
      - {colours: [red], volume_ml: 80}
      - {colours: [black, blue], volume_ml: 60}
  - name: sea
    layers:
      - {colours: [blue], volume_ml: 100}
      - {colours: {blue: 40, yellow: 40}}
  - name: night
    layers:
      - {colours: [black], volume_ml: 100}
      - {colours: [red, black], volume_ml: 80}
