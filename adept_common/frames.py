"""Frame names of the robot description and of the sensor chain, in one place."""

BASE_FRAME = 'base_link'
# The JR3's measuring frame in the URDF (raw gauges are expressed in it).
SENSOR_FRAME = 'jr3_sensor'
# ft_sensor's frame id before its start-up tare: the wrench is zero and must not be acted on.
UNTARED_FRAME = 'untared'
# The tool point the attractor and the supervisor's poses refer to (the grasped part's tip).
TOOL_FRAME = 'tcp'
