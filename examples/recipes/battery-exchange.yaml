# Battery-exchange scenario: one piece of two layers on examples/plants/battery.yaml, whose
# only working AGV starts at 30.6 % charge. Between the layers it is exchanged for the spare.
#   pipeless run examples/recipes/battery-exchange.yaml --plant examples/plants/battery.yaml
name: battery-exchange
pieces:
  - name: dawn
    layers:
      - {colours: [yellow], volume_ml: 60}
      - {colours: [red], volume_ml: 60}
