# pipeless camera model (OpenCV conventions; plant frame in mm)
image:
  width: 1000
  height: 750
model: fisheye
K:
- - 436.09395082954444
  - 0.0
  - 493.53436322116806
- - 0.0
  - 435.0721294351766
  - 377.5018087578041
- - 0.0
  - 0.0
  - 1.0
dist:
- 0.039308873457247345
- 0.039625104995770384
- -0.030426231927862275
- 0.007610993646009234
led_height_mm: 110.0
meta:
  calibration:
    rms_px: 0.2653
    heldout_rms_px: 0.2665
    views_used: 21
    board: 15x9
    square_mm: 26.0
    coverage: 0.7133
    fov_deg: 151.1
