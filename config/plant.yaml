# The simulator's secret ground truth: the AdeptOne's non-idealities as identified in thesis
# ch. 3 (see ../shared/thesis/DIGEST.md). Only adept_sim reads this file; the controller uses
# config/identified.yaml. All in actuator space: motor 3 in N (nut travel), the others in N m.
# Order: motor1, motor2, motor3, motor4.
friction:
  # Coulomb level, static (breakaway) level and Stribeck velocity: the friction limit is
  # coulomb + (static - coulomb) * exp(-(|v| / stribeck_velocity)^2) + viscous * |v|.
  # J1: 10.9 N m at 0.05 rad/s falling to 8.7 N m at 0.3 rad/s, rising after (thesis 3.2.2).
  coulomb: [8.0, 4.5, 12.0, 0.37]
  static: [11.6, 5.0, 13.5, 0.40]
  stribeck_velocity: [0.1, 0.1, 0.005, 0.5]
  # J3: viscous friction noticeable even at low speed; J4: viscous friction dominant.
  viscous: [2.2, 1.0, 40.0, 0.12]
# Gravity load on joint 3 (N, thesis 3.1.2: 51 N). The URDF's 10 kg moving with joint 3
# (thesis 3.3) weigh 98 N; a counterbalance force carries the difference (47 N). It reaches
# motor 4 through the nut and bolt as L * 51 N = 0.21 N m (thesis 3.2.2).
gravity_load_j3_n: 51.0
# The J2 belt's wind-up (thesis 3.2, Fig. 3.8): the torque to keep J2 moving rises slightly
# toward its positive extremity and falls toward its negative one; not Coulomb friction (the
# thesis took the mid-range average). A spring-like torque -k q2 on joint 2, 0 mid-range:
# 0.5 N m at the ends of its +-2.565 rad.
windup_j2_nm_per_rad: 0.2
# Motor output characterization (thesis 3.1): output = f(command), odd-symmetric, piecewise
# linear through these (command, output) points for command >= 0 and extrapolated with the
# last segment's slope. J1/J2 dead bands of 3 and 2 N m; J3 output = command / 0.75;
# J4 +0.3 N m offset, very non-linear below 0.6 N m, saturating at 4.3 N m above 2.7 N m.
motor_output:
  motor1: {command: [0.0, 3.0, 4.0], output: [0.0, 0.0, 1.0]}
  motor2: {command: [0.0, 2.0, 3.0], output: [0.0, 0.0, 1.0]}
  motor3: {command: [0.0, 0.75], output: [0.0, 1.0]}
  motor4: {command: [0.0, 0.3, 2.7, 2.8, 3.8], output: [0.0, 0.6, 3.0, 4.3, 4.3]}
# The amplifiers' output offset while powered (N m; N for motor 3), commanded 0 or not.
# Motor 3 delivers 2.5 N less upward force than its curve: the tracking sweeps of 3.2, which
# read the commands, see 53.5 N of J3 gravity where the hand test with motor power off sees
# the true 51 N (thesis 3.2: "between 53 N and 54 N", 51 N in 3.1).
output_offset: [0.0, 0.0, -2.5, 0.0]
# Actuator saturation applied to the command (thesis 3.1.2: 38 and 33 N m in software).
command_limit: [38.0, 33.0, 250.0, 10.0]
# The RCC below the sensor: lateral springs, tilt about the remote centre, stiff in z.
rcc:
  lateral_stiffness_n_per_m: 8000.0
  lateral_damping_n_s_per_m: 40.0
  tilt_stiffness_nm_per_rad: 60.0
  tilt_damping_nm_s_per_rad: 0.3
  locked_at_start: true
# The break-away device between the tool changer and the JR3 (thesis ch. 2): a tangential
# force or a bending moment through it above these disengages the lower end-effector, which
# then dangles on its tether. Above the largest loads of the seeded assemblies before the
# amplifier offset and J4's viscous friction (measured: 151 N and 35 N m, the clutch under
# ifc); with them the clutch's NAC + locked RCC search tripped it on 2-4 of 30 seeds (257-306
# N) until the improved strategy's yaw turns were smoothed with the RCC locked (README, the
# forward clutch). Far below what would damage the stack.
# A detent must be pushed over for duration_s: the contact solver's one-step spikes (257 N for
# 1 ms, a key's corner on a plate's rim in the peg-in-maze) are no load it feels.
breakaway:
  tangential_force_n: 250.0
  bending_moment_nm: 60.0
  duration_s: 0.003
# The raw gauge output of the sensor: raw = crosstalk @ wrench_sensor + bias. The ft_sensor
# node's decoupling matrix undoes the crosstalk (the vendor matrix of thesis ch. 2).
sensor:
  crosstalk: [1.02, 0.03, -0.02, 0.0, 0.0, 0.0,
              -0.04, 0.97, 0.03, 0.0, 0.0, 0.0,
              0.02, -0.03, 1.05, 0.0, 0.0, 0.0,
              0.0, 0.0, 0.0, 0.98, 0.02, 0.01,
              0.0, 0.0, 0.0, -0.02, 1.03, 0.0,
              0.0, 0.0, 0.0, 0.01, 0.0, 0.96]
  bias: [3.2, -2.1, 6.5, 0.15, -0.08, 0.05]
