"""Drive simulation: ``simulate(road, speed, vehicle) -> Drive``; many in parallel with
``simulate_batch(cases)``."""

from truckroad_sim.provenance import provenance
from truckroad_sim.sim.batch import Case, simulate_batch
from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.equilibrium import static_state_on_road
from truckroad_sim.sim.simulate import simulate
from truckroad_sim.sim.truck import RoadLike, SimulationDivergedError, road_heights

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
