# The smallest useful recipe (used by the tests): one piece, two single-colour layers.
name: small
pieces:
  - name: chip
    layers:
      - {colours: [red], volume_ml: 50}
      - {colours: [yellow], volume_ml: 50}
