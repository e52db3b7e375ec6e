"""The rail of the eval tests' real runs, written once (``short_rail.json``).

6 cm with one bend of about 6.3 mm radius (the default rail's tightest; the rails'
feasibility check refuses bends tighter than the ring's core), so a seed takes about a
second and the novice (the sweep's failure fallback) still fails on it. A JSON file, so
that ``benchmarks/bench_runner.py`` (which must not import the tests) reads the same rail.
"""

from pathlib import Path

from ringrail.geometry import as_rail_spec

SHORT_JSON = Path(__file__).with_name("short_rail.json")
SHORT = as_rail_spec(SHORT_JSON)
