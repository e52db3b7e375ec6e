"""Rail curves, wire and ring geometry, clearance."""
