%YAML:1.0
---
# A robot's own phone camera at 640x480 (as written by `arena calibrate run`).
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.021e+02, 0., 3.187e+02, 0., 5.018e+02, 2.413e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 8.7e-02, -1.93e-01, 2.0e-04, 5.0e-04, 9.1e-02 ]
rms: 0.37
