"""J1939 CAN frames and logs of the air-suspension ECU (python-can, cantools).

The shipped DBC (:func:`dbc_path`) defines ASC1, ASC2, ASC3, ASC4, ASC6, VW and CCVS1 as
in the J1939 Digital Annex, and the J1939 Request (RQST) a logger sends to poll the ECU;
its cycle times and requestable flags are what :func:`encode` sends
(:func:`declared_schedule`). :func:`encode` turns :class:`~truckroad_sim.sensors.BusSignals`
into frames, :func:`write_log` / :func:`read_log` move them through python-can's BLF,
ASC, CSV, MF4 formats, :func:`decode` gives time series with units, and :func:`replay`
puts a log live on a bus. Reading counts what it leaves out and warns
(:class:`CanLogWarning`) about truncated or damaged logs and mismatched sidecars.
"""

from truckroad_sim.can.codec import (
    FRAME_TIME,
    RESPONSE_TIME,
    DecodedLog,
    DecodedSignal,
    decode,
    encode,
)
from truckroad_sim.can.dbc import (
    PGN_MASK,
    dbc_path,
    declared_schedule,
    layouts,
    load_database,
    pack,
    unpack,
)
from truckroad_sim.can.frames import (
    CanLogWarning,
    Frames,
    clean_stale_temps,
    j1939_id,
    pgn_of,
    read_log,
    write_log,
)
from truckroad_sim.can.replay import replay
from truckroad_sim.can.requests import encode_level_requests, level_schedule

__all__ = [
    "FRAME_TIME",
    "PGN_MASK",
    "RESPONSE_TIME",
    "CanLogWarning",
    "DecodedLog",
    "DecodedSignal",
    "Frames",
    "clean_stale_temps",
    "dbc_path",
    "declared_schedule",
    "decode",
    "encode",
    "encode_level_requests",
    "j1939_id",
    "layouts",
    "level_schedule",
    "load_database",
    "pack",
    "pgn_of",
    "read_log",
    "replay",
    "unpack",
    "write_log",
]
