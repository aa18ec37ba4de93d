"""Live replay of frames onto a python-can bus (virtual in tests, socketcan on a truck rig)."""

from __future__ import annotations

import time
from collections.abc import Callable

from truckroad_sim.can.frames import Frames

__all__ = ["replay"]


def replay(
    frames: Frames,
    bus,
    rate: float | None = 1.0,
    *,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Send frames onto ``bus`` with their simulated time stamps.

    Parameters
    ----------
    frames : Frames
        What to send, in time order.
    bus : can.BusABC
        Any python-can bus. A virtual bus created with ``preserve_timestamps=True``
        delivers the simulated time stamps to its receivers.
    rate : float or None
        Playback speed: 1.0 = real time, 10.0 = ten times faster, None = as fast as
        possible.
    clock, sleep : callable
        Time source and sleep (injectable for tests).

    Returns
    -------
    int
        Number of frames sent.
    """
    if rate is not None and not rate > 0:
        raise ValueError(f"replay rate must be positive (1 = real time) or None, got {rate!r}")
    messages = frames.to_messages()
    if not messages:
        return 0
    t0_sim, t0_wall = messages[0].timestamp, clock()
    for msg in messages:
        if rate is not None:
            due = t0_wall + (msg.timestamp - t0_sim) / rate
            wait = due - clock()
            if wait > 0:
                sleep(wait)
        bus.send(msg)
    return len(messages)
