"""Recording and replay of runs in rosbag2-layout MCAP files.

The recorder and player nodes over pure cores (recording policy, playback schedule), and the
bag command (info, recover, plot, render, redrive). The nodes use only adept_common; the
bag command's render and redrive use the registered assemblies.
"""
