"""The task level: the hybrid-automaton engine, behaviours, assemblies, the supervisor node."""
