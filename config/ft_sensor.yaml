# The JR3 board: the vendor decoupling matrix, noise, saturation, filter. Loaded by every
# `bringup` run. The matrix undoes the gauges' crosstalk to a calibration's accuracy, not
# exactly (thesis ch. 2: ~1 N on the forces, ~0.5 N m on the torques): decoupling @ crosstalk
# = I + a residual of 0.5-0.8% per force axis, 1.2-1.5% on the tilt moments and 0.5% on the
# z moment (motor 4's characterization reads it: 2% biased its gravity load by 8%),
# block-diagonal (no force reads as a moment): about 1 N at 90 N, 0.5 N m at 20 N m.
ft_sensor:
  ros__parameters:
    decoupling_matrix: [0.985284, -0.026640, 0.017243, 0.000000, 0.000000, 0.000000,
                        0.037535, 1.024006, -0.026257, 0.000000, 0.000000, 0.000000,
                        -0.016181, 0.026859, 0.958924, 0.000000, 0.000000, 0.000000,
                        0.000000, 0.000000, 0.000000, 1.004969, -0.011747, -0.010468,
                        0.000000, 0.000000, 0.000000, 0.013883, 0.982255, 0.004022,
                        0.000000, 0.000000, 0.000000, -0.005552, -0.003776, 1.036516]
