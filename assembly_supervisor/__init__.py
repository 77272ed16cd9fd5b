"""The task level: automata, assemblies, recording, bring-up and the demo."""
