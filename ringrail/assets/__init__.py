"""Hand-written MJCF of the PSM, ring and rail scene (see README.md beside this file)."""
