"""The rail of the eval tests' real runs, written once.

6 cm with one bend of about 6.3 mm radius (the default rail's tightest; the rails'
feasibility check refuses bends tighter than the ring's core), so a seed takes about a
second and the novice (the sweep's failure fallback) still fails on it.
"""

from ringrail.geometry import RailSpec

SHORT = RailSpec(
    control_points=(
        (-0.03, 0, 0.03),
        (-0.015, 0, 0.03),
        (0, 0.008, 0.03),
        (0.015, 0, 0.031),
        (0.03, 0, 0.03),
    ),
    name="short",
)
