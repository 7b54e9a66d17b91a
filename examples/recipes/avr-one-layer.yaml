# One piece, one single-colour layer: the end-to-end run on the emulated Mega image
# (tests/e2e/test_avr_run.py, with examples/plants/avr-test.yaml).
name: avr-one-layer
pieces:
  - name: chip
    layers:
      - {colours: [red], volume_ml: 50}
