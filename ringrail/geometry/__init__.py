"""Rail curves, wire and ring geometry, clearance. Never imports MuJoCo.

>>> from ringrail.geometry import RailSpec, Rail
>>> rail = Rail(RailSpec.default())
"""

from ringrail.geometry.rail import Rail
from ringrail.geometry.spec import RailSpec

__all__ = ["Rail", "RailSpec"]
