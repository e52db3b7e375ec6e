"""Rail curves, wire and ring geometry, clearance. Never imports MuJoCo.

>>> from ringrail.geometry import RailSpec, Rail
>>> rail = Rail(RailSpec.default())
"""

from ringrail.geometry.rail import Rail
from ringrail.geometry.spec import RailSpec
from ringrail.geometry.catalog import as_rail_spec

__all__ = ["Rail", "RailSpec", "as_rail_spec"]
