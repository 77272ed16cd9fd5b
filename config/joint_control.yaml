# Joint PD instead of the default NAC: what `demo` uses to move through Cartesian targets.
nac_controller:
  ros__parameters:
    mode: pd
