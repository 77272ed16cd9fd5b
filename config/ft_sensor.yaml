# The JR3 board: the vendor decoupling matrix (the inverse of the gauges' crosstalk), noise,
# saturation, filter. Loaded by every `bringup` run.
ft_sensor:
  ros__parameters:
    decoupling_matrix: [0.978846, -0.029671, 0.019492, 0.0, 0.0, 0.0,
                        0.040905, 1.028778, -0.028615, 0.0, 0.0, 0.0,
                        -0.017476, 0.029959, 0.951192, 0.0, 0.0, 0.0,
                        0.0, 0.0, 0.0, 1.020112, -0.019808, -0.010626,
                        0.0, 0.0, 0.0, 0.019808, 0.970489, -0.000206,
                        0.0, 0.0, 0.0, -0.010626, 0.000206, 1.041777]
