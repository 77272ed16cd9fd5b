"""The plant: PyBullet AdeptOne with its non-idealities, the JR3-like sensor (core and nodes)."""
