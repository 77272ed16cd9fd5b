"""The registered assemblies, one automaton module each (adept_common.registry)."""
