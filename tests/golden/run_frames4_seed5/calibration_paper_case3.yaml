%YAML:1.0
---
image_width: 1024
image_height: 1024
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 3.0312134447301773e+03, 0., 5.9452004172051363e+02, 0.,
       3.0312134447301773e+03, 4.6812354408658251e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
pixel_pitch_mm: 1.4999999999999999e-02
note: "OpenCV frame = starcal camera frame rotated 180 deg about the boresight"
