# What the controller knows about the robot: the thesis' published identification (ch. 3).
# The identification issue replaces this file with values measured on the running simulator.
# Actuator space: motor1, motor2 (N m), motor3 (N, nut travel), motor4 (N m).
coulomb_friction: [8.0, 4.5, 12.0, 0.37]     # 3.2: lowest credible values
gravity_load: [0.0, 0.0, 51.0, 0.21]         # 3.1.2 / 3.2.2: J3 51 N, J4 0.21 N m
inertia: [6.5, 2.1, 18.0, 0.008]             # 3.3: apparent inertias at the 90 deg pose
viscous_friction: [0.0, 0.0, 0.0, 0.1]       # N m s/rad, fed forward on planned motion;
                                             # 3.3 found J4 viscous-dominated but gave no
                                             # value: ours (identify), rounded down
dead_band: [3.0, 2.0, 0.0, 0.0]              # eq. 3.1.7, 3.1.8
motor3_scale: 0.75                           # 3.1.3: command = 0.75 * desired
motor3_offset: 0.0                           # N, its amplifier's output offset (not in the
                                             # thesis: command = 0.75 (desired - offset))
motor4_offset: 0.3                           # 3.1.3: command = desired - 0.3 above 0.6 N m
motor4_threshold: 0.6                        #        command = desired / 2 below it
command_limit: [38.0, 33.0, 250.0, 10.0]     # software saturation of the command
