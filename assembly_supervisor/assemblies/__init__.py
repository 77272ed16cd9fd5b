"""assembly_supervisor/assemblies."""
