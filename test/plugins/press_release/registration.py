"""A toy assembly registered from the test directory alone: press on a plate and release.

Named in FGA_ASSEMBLY_PLUGINS, this file adds the assembly to every process of a graph; its
two sides are the fixture and automaton modules beside it.
"""

from adept_common.registry import Registration

REGISTRATIONS = (Registration('press_release', fixture='fixture.py', automaton='automaton.py'),)
