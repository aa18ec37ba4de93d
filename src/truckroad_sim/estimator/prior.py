"""What an estimator on a real truck knows about its suspension: a declared parameter prior.

A fleet estimator does not have the truck's true parameters. It has a data sheet
(nominal values with tolerances) and what the bus tells while driving: the axle load
from the VW message. :class:`ParameterPrior` turns the two into the
:class:`~truckroad_sim.estimator.QuarterCar` the estimator uses:

* ``Ms`` per side = half the VW axle load minus the data sheet's unsprung mass (the
  axle weight includes the axle);
* ``ks`` of an air spring scales with the load it carries (the bellows pressure, and
  with it the rate at constant height, is proportional to the load; the atmospheric
  term is left out), so the data-sheet rate is quoted at a reference sprung mass;
* ``Mus``, ``kt`` and ``c`` are the data-sheet values.

``tolerance`` holds the relative half-widths of the data sheet. :meth:`ParameterPrior.draw`
draws one truck's deviation from the data sheet (uniform within the tolerances): the
"parameter-prior error" of the error budget. The default :data:`THESIS_PRIOR` takes
the nominal values of table 3.1 (Lundström 2009); its tolerances are engineering
estimates (spring and tyre rates +/-10 %, unsprung mass +/-10 %, damping +/-20 %:
dampers are specified loosely and wear).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from truckroad_sim.estimator.model import QuarterCar
from truckroad_sim.thesis import THESIS_QUARTER_CAR

__all__ = ["THESIS_PRIOR", "ParameterPrior"]


def _tolerances(d: Mapping[str, float]) -> Mapping[str, float]:
    return MappingProxyType(dict(d))


@dataclass(frozen=True)
class ParameterPrior:
    """Nominal data-sheet values of one axle corner, with tolerances.

    Parameters
    ----------
    mus : float
        Unsprung mass per side [kg].
    ks : float
        Suspension rate at the wheel [N/m] at the reference sprung mass ``ms_ref``.
    kt : float
        Tyre rate [N/m].
    c : float
        Linear damping at the wheel [N s/m].
    ms_ref : float
        Sprung mass per side [kg] at which ``ks`` is quoted; also the sprung mass used
        when no axle load is known.
    air_spring : bool
        Scale ``ks`` with the sprung mass (air springs); False keeps ``ks`` fixed.
    travel : (float, float)
        Travel [m] from the design height to the bump stop and to the rebound stop (the
        estimator's non-linearity guard refuses records that come near either).
    tolerance : mapping of str to float
        Relative half-width of the data sheet per parameter (``"mus", "ks", "kt", "c"``).
    source : str
        Where the values come from (recorded in results).
    """

    mus: float
    ks: float
    kt: float
    c: float
    ms_ref: float
    air_spring: bool = True
    travel: tuple[float, float] = (0.075, 0.100)
    tolerance: Mapping[str, float] = field(
        default_factory=lambda: _tolerances({"mus": 0.1, "ks": 0.1, "kt": 0.1, "c": 0.2})
    )
    source: str = "data sheet"

    def __post_init__(self) -> None:
        for name in ("mus", "ks", "kt", "c", "ms_ref"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"prior {name} must be a positive number (SI units), got {v!r}")
        unknown = set(self.tolerance) - {"mus", "ks", "kt", "c"}
        if unknown:
            raise ValueError(
                f"prior tolerance for unknown parameter(s) {sorted(unknown)}: use mus, ks, kt, c"
            )
        for k, v in self.tolerance.items():
            if not 0 <= v < 1:
                raise ValueError(f"prior tolerance {k} = {v!r}: a relative half-width in [0, 1)")
        object.__setattr__(self, "tolerance", _tolerances(self.tolerance))

    def model(self, axle_load: float | None = None) -> QuarterCar:
        """The quarter-car for a VW axle load [kg] (None: the reference sprung mass).

        Raises
        ------
        ValueError
            When the load is not a positive number or leaves no sprung mass.
        """
        if axle_load is None:
            ms = self.ms_ref
        else:
            if not (axle_load > 0 and math.isfinite(axle_load)):
                raise ValueError(f"axle load must be a positive number of kg, got {axle_load!r}")
            ms = axle_load / 2.0 - self.mus
            if ms <= 0:
                raise ValueError(
                    f"axle load {axle_load:g} kg leaves no sprung mass after the data sheet's "
                    f"unsprung {self.mus:g} kg per side"
                )
        ks = self.ks * (ms / self.ms_ref if self.air_spring else 1.0)
        return QuarterCar(ms=ms, mus=self.mus, ks=ks, kt=self.kt, c=self.c)

    def draw(self, rng: np.random.Generator, scale: float = 1.0) -> ParameterPrior:
        """One truck's data-sheet deviation: each toleranced value times ``1 + scale u``,
        ``u`` uniform in ``[-tol, tol]`` (``scale = 0`` returns the prior unchanged)."""
        if scale == 0:
            return self
        changes = {
            k: getattr(self, k) * (1.0 + scale * float(rng.uniform(-tol, tol)))
            for k, tol in sorted(self.tolerance.items())
        }
        return ParameterPrior(
            mus=changes.get("mus", self.mus),
            ks=changes.get("ks", self.ks),
            kt=changes.get("kt", self.kt),
            c=changes.get("c", self.c),
            ms_ref=self.ms_ref,
            air_spring=self.air_spring,
            travel=self.travel,
            tolerance=self.tolerance,
            source=f"{self.source}, drawn within {scale:g} x tolerance",
        )


#: Table 3.1 (Lundström 2009) as the data sheet: ks quoted at Ms = 2591 kg per side; the
#: travel to the stops is an engineering estimate (75 mm bump, 100 mm rebound).
THESIS_PRIOR = ParameterPrior(
    mus=THESIS_QUARTER_CAR["mus"],
    ks=THESIS_QUARTER_CAR["ks"],
    kt=THESIS_QUARTER_CAR["kt"],
    c=THESIS_QUARTER_CAR["c"],
    ms_ref=THESIS_QUARTER_CAR["ms"],
    source="thesis table 3.1",
)
