"""CAN encoding and log writing speed, measured (not asserted).

Run: ``python benchmarks/bench_can.py [--quick]``.

Encodes one hour of the suspension ECU's traffic (ASC1 and CCVS1 broadcast at 10 Hz, ASC3
and ASC4 polled at 20 Hz and VW at 1 Hz, each answer after its J1939 request) from a
synthetic 100 Hz drive, writes it as BLF and ASC through
python-can, and reports the time per hour of traffic at the issue's reference load of
100 frames/s. The baseline, run in the same process, is python-can writing the same
number of ready-made ``can.Message`` objects (the floor any python-can writer pays).
"""

from __future__ import annotations

import argparse
import tempfile
import time
import types
from pathlib import Path

import numpy as np
from timing import median_time

from truckroad_sim.can import encode, write_log
from truckroad_sim.sensors import bus_signals_from_drive


def synthetic_drive(seconds: float, fs: float = 100.0) -> types.SimpleNamespace:
    t = np.arange(0, seconds, 1 / fs)
    n = t.size
    ext = np.zeros((n, 4))
    ext[:, 2] = 0.01 * np.sin(2 * np.pi * 1.5 * t)
    ext[:, 3] = 0.01 * np.sin(2 * np.pi * 1.1 * t)
    return types.SimpleNamespace(
        t=t,
        speed=np.full(n, 22.0),
        level=ext[:, 2],
        extension=ext,
        bellows_pressure=np.full((n, 2), 5.6e5),
        level_command=np.zeros(n),
        valve=np.zeros(n),
        bumpstop_force=np.zeros((n, 4)),
        tyre_force=np.full((n, 4), 12500.0),
        meta={"vehicle": {"geometry": {"bellows_spacing_rear": 1.25, "sensor_y": 0.43}}},
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 minutes of traffic, fewer repeats")
    args = ap.parse_args()
    seconds = 600.0 if args.quick else 3600.0
    repeat = 3 if args.quick else 5
    rng = np.random.default_rng(0)
    drive = synthetic_drive(seconds)
    t0 = time.perf_counter()
    bus = bus_signals_from_drive(drive, rng, "thesis_observed", "thesis_observed")
    t_chain = time.perf_counter() - t0
    frames = encode(bus, rng)
    rate = len(frames) / seconds
    t_encode = median_time(lambda: encode(bus, np.random.default_rng(1)), repeat)
    with tempfile.TemporaryDirectory() as tmp:
        blf, asc = Path(tmp) / "x.blf", Path(tmp) / "x.asc"
        t_blf = median_time(lambda: write_log(frames, blf), repeat)
        t_asc = median_time(lambda: write_log(frames, asc), repeat)
        messages = frames.to_messages()

        def baseline():
            import can

            with can.BLFWriter(str(Path(tmp) / "base.blf")) as w:
                for m in messages:
                    w.on_message_received(m)

        t_base = median_time(baseline, repeat)
    per_hour = 100.0 * 3600.0 / len(frames)  # scale to 1 h at 100 frames/s
    print(f"traffic: {len(frames)} frames in {seconds:.0f} s ({rate:.1f} frames/s)")
    print(f"signal chains (sensor -> ECU, once): {t_chain:.3f} s")
    print(
        f"encode            {t_encode:.3f} s  -> {t_encode * per_hour:.3f} s per hour "
        "at 100 frames/s"
    )
    print(
        f"encode + BLF      {t_encode + t_blf:.3f} s  -> "
        f"{(t_encode + t_blf) * per_hour:.3f} s per hour at 100 frames/s"
    )
    print(
        f"encode + ASC      {t_encode + t_asc:.3f} s  -> "
        f"{(t_encode + t_asc) * per_hour:.3f} s per hour at 100 frames/s"
    )
    print(
        f"baseline: python-can BLFWriter on ready messages {t_base:.3f} s; "
        f"ours (encode + BLF) / baseline = {(t_encode + t_blf) / t_base:.2f}"
    )


if __name__ == "__main__":
    main()
