"""Drive simulation: ``simulate(road, speed, vehicle) -> Drive``."""

from truckroad_sim.sim.drive import Drive, provenance
from truckroad_sim.sim.simulate import (
    RoadLike,
    SimulationDivergedError,
    road_heights,
    simulate,
    static_state_on_road,
)

__all__ = [
    "Drive",
    "RoadLike",
    "SimulationDivergedError",
    "provenance",
    "road_heights",
    "simulate",
    "static_state_on_road",
]
