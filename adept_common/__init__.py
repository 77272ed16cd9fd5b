"""The shared layer under the plant and the controller.

The robot description (joint names, transmission, kinematics: `robot`), package resources,
time and seed conventions, frame names, the assembly registry, and the ROS plumbing
(`adept_common.ros`). Nothing here imports adept_sim, adept_nac or anything above them.
"""
