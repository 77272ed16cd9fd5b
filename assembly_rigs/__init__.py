"""Rigs above the product nodes: closed loops without ROS, offline trials, the graph harness.

Also the top-level tools built on them: bringup (our launch), demo (the main job), campaigns.
Imports run downward only: rigs may import every package, none imports the rigs.
"""
