"""Drive simulation: ``simulate(road, speed, vehicle) -> Drive``; many in parallel with
``simulate_batch(cases)``."""

from truckroad_sim.provenance import provenance
from truckroad_sim.sim.batch import Case, simulate_batch
from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.simulate import (
    RoadLike,
    SimulationDivergedError,
    road_heights,
    simulate,
    static_state_on_road,
)

__all__ = [
    "Case",
    "Drive",
    "RoadLike",
    "SimulationDivergedError",
    "provenance",
    "road_heights",
    "simulate",
    "simulate_batch",
    "static_state_on_road",
]
