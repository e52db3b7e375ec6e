"""Rail curves, wire and ring geometry, clearance, rail families. Never imports MuJoCo.

>>> from ringrail.geometry import RailSpec, Rail, as_rail_spec
>>> rail = Rail(RailSpec.default())
>>> spec = as_rail_spec("spatial:hard:7")   # a usable rail of a family, by name
"""

from ringrail.geometry.spec import RailSpec
from ringrail.geometry.rail import Rail
from ringrail.geometry.catalog import as_rail_spec, sample_rail
from ringrail.geometry.families import FAMILIES, LEVELS

__all__ = ["FAMILIES", "LEVELS", "Rail", "RailSpec", "as_rail_spec", "sample_rail"]
