"""Sensors and the air-suspension ECU signal chain (numpy/scipy only)."""

from truckroad_sim.sensors.bus import BusSignals, bus_signals_from_drive
from truckroad_sim.sensors.chain import (
    PRESETS,
    Broadcast,
    LeverKinematics,
    LowPass,
    SampledSignal,
    SignalChain,
    chain_preset,
    quantise,
)
from truckroad_sim.sensors.decimate import decimate, decimation_stages

__all__ = [
    "PRESETS",
    "Broadcast",
    "BusSignals",
    "LeverKinematics",
    "LowPass",
    "SampledSignal",
    "SignalChain",
    "bus_signals_from_drive",
    "chain_preset",
    "decimate",
    "decimation_stages",
    "quantise",
]
