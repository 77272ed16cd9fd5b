"""A fault-injection assembly from the test directory: slide the part into a wall at speed.

Named in FGA_ASSEMBLY_PLUGINS; the break-away device or the force limit must end it.
"""

from adept_common.registry import Registration

REGISTRATIONS = (Registration('wall_ram', fixture='fixture.py', automaton='automaton.py'),)
