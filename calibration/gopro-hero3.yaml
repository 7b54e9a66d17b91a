# pipeless camera model (OpenCV conventions; plant frame in mm)
image:
  width: 1000
  height: 750
model: fisheye
K:
- - 436.9390264869541
  - 0.0
  - 493.69745744397125
- - 0.0
  - 435.71638705878536
  - 379.17725242771104
- - 0.0
  - 0.0
  - 1.0
dist:
- 0.040081753272990815
- 0.03739786591308909
- -0.028706283386017398
- 0.00709437152151159
led_height_mm: 110.0
meta:
  calibration:
    rms_px: 0.3055
    heldout_rms_px: 0.2998
    views_used: 22
    board: 15x9
    square_mm: 26.0
    coverage: 0.7133
