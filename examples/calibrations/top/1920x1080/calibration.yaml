%YAML:1.0
---
# Overhead phone camera at 1920x1080 (as written by `arena calibrate run`).
image_width: 1920
image_height: 1080
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.5402e+03, 0., 9.5731e+02, 0., 1.5398e+03, 5.3655e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 1.12e-01, -2.41e-01, 4.0e-04, -3.0e-04, 1.05e-01 ]
rms: 0.41
