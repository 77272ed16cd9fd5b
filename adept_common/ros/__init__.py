"""ROS plumbing shared by every node: node idiom, parameters, QoS, fast CDR, message decoding.

The only part of adept_common that imports rclpy; the pure cores never import it.
"""
