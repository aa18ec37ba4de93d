"""The thesis's quarter-car parameters (Lundström 2009, table 3.1), kept in one place.

The estimator's default model (:class:`truckroad_sim.estimator.QuarterCar`) and the
``thesis`` vehicle preset (:mod:`truckroad_sim.vehicle.params`) both read this table, and
a test ties the preset's simulated rear corner to it. No simulator import: the estimator
stage depends on this module.

==========  ===========  ========  ====================================================
name        value        unit      meaning
==========  ===========  ========  ====================================================
``ms``      2591         kg        sprung mass per rear corner (half the axle's share)
``mus``     600          kg        unsprung mass per rear corner
``ks``      297 490      N/m       suspension stiffness at the wheel (297.49 N/mm)
``kt``      1 700 000    N/m       tyre vertical stiffness (1700 N/mm)
``c``       31 835       N s/m     linear damping coefficient at the wheel
==========  ===========  ========  ====================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["THESIS_QUARTER_CAR", "THESIS_TABLE_3_1", "ThesisParameter"]


@dataclass(frozen=True)
class ThesisParameter:
    """One row of table 3.1: symbol, value in SI units, unit, meaning."""

    name: str
    value: float
    unit: str
    meaning: str


#: Table 3.1 of Lundström (2009), SI units.
THESIS_TABLE_3_1: tuple[ThesisParameter, ...] = (
    ThesisParameter("ms", 2591.0, "kg", "sprung mass per rear corner"),
    ThesisParameter("mus", 600.0, "kg", "unsprung mass per rear corner"),
    ThesisParameter("ks", 297.49e3, "N/m", "suspension stiffness at the wheel"),
    ThesisParameter("kt", 1700.0e3, "N/m", "tyre vertical stiffness"),
    ThesisParameter("c", 31835.0, "N s/m", "linear damping coefficient at the wheel"),
)

#: The same table as a read-only mapping name -> value [SI].
THESIS_QUARTER_CAR = MappingProxyType({p.name: p.value for p in THESIS_TABLE_3_1})
