"""Realism anchor: dynamic load coefficient of the drive axle at 80 km/h.

The dynamic load coefficient DLC = std(F) / mean(F) of the tyre force F is the measure
of dynamic wheel load used by the OECD DIVINE programme (Dynamic Interaction between
Vehicles and Infrastructure Experiment, final report, OECD 1998) and by Cebon (Handbook
of Vehicle-Road Interaction, 1999). For air-suspended drive axles of heavy trucks at
about 80 km/h both report roughly 0.05-0.10 on smooth roads and 0.15-0.30 on rough
roads (steel leaf suspensions about twice that); see ``models/README.md``.

This script drives the laden (40 t combination) and the unladen tractor at 22.22 m/s
over ISO 8608 class-mean roads of classes A to D (A is a smooth motorway, C and D rough
secondary roads), several seeds each, with point-contact undamped tyres (the default)
and with the tandem-cam footprint plus tyre damping (``[vehicle.realism]``), and writes
per-wheel and per-axle DLC of the drive (rear) axle to a CSV (default
``results/realism/dlc_drive_axle.csv``). The first 5 s (static start) are discarded.

Run: ``PYTHONPATH=src python benchmarks/realism_dlc.py [--km 2] [--seeds 3] [--out PATH]
[--presets laden_40t unladen]`` (the committed files: the default, and ``--presets
combination_40t --out results/realism/dlc_drive_axle_combination.csv``, the tractor with
its articulated semitrailer).
"""

from __future__ import annotations

import argparse
import csv
import io
import time
from pathlib import Path

import numpy as np

from truckroad_sim.io import atomic_write_text
from truckroad_sim.provenance import provenance
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.scenario import RealismScenario
from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import build_model, preset

SPEED = 80.0 / 3.6  # [m/s]
SETTLE = 5.0  # [s] discarded after the static start
CLASSES = ("A", "B", "C", "D")
TYRES = {
    "point": RealismScenario(),
    "tandem+damping": RealismScenario(tyre_footprint="tandem", tyre_damping=True),
}


def dlc(f: np.ndarray) -> float:
    """std / mean of a force history [-]."""
    return float(np.std(f) / np.mean(f))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--km", type=float, default=2.0, help="road length per drive [km]")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("results/realism/dlc_drive_axle.csv"))
    ap.add_argument("--presets", nargs="+", default=["laden_40t", "unladen"])
    args = ap.parse_args()
    rows = []
    t0 = time.perf_counter()
    length = args.km * 1000.0
    for load in args.presets:
        for tyre, sw in TYRES.items():
            tm = build_model(sw.apply(preset(load)))
            for cls in CLASSES:
                for s in range(args.seeds):
                    seed = 1000 * CLASSES.index(cls) + s
                    road = generate(RoadSpec.iso(cls, length), seed)
                    d = simulate(road, SPEED, tm, seed=seed, case=f"dlc_{load}_{cls}_{s}")
                    keep = d.t >= SETTLE
                    f = d.tyre_force[keep]
                    rows.append(
                        {
                            "preset": load,
                            "tyres": tyre,
                            "iso_class": cls,
                            "seed": seed,
                            "speed_m_s": round(SPEED, 4),
                            "duration_s": round(float(d.t[keep][-1] - d.t[keep][0]), 3),
                            "mean_force_rear_left_N": round(float(f[:, 2].mean()), 1),
                            "dlc_rear_left": round(dlc(f[:, 2]), 5),
                            "dlc_rear_right": round(dlc(f[:, 3]), 5),
                            "dlc_rear_axle": round(dlc(f[:, 2] + f[:, 3]), 5),
                            "dlc_front_left": round(dlc(f[:, 0]), 5),
                            "lift_off_rear_left": round(float(d.lift_off[keep, 2].mean()), 5),
                        }
                    )
                    r = rows[-1]
                    print(
                        f"{load:9s} {tyre:15s} class {cls} seed {seed:4d}: DLC rear left "
                        f"{r['dlc_rear_left']:.3f}, axle {r['dlc_rear_axle']:.3f} "
                        f"({time.perf_counter() - t0:.0f} s)",
                        flush=True,
                    )
    buf = io.StringIO()
    prov = provenance()
    buf.write(
        f"# DLC of the drive axle at {SPEED:.2f} m/s, ISO 8608 class-mean roads, "
        f"{args.km:g} km each, first {SETTLE:g} s dropped; truckroad_sim "
        f"{prov['truckroad_sim']}, mujoco {prov['mujoco']}; benchmarks/realism_dlc.py\n"
    )
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, buf.getvalue())
    print(f"wrote {args.out}")
    # Summary: mean over seeds.
    print(f"{'preset':9s} {'tyres':15s} " + " ".join(f"{c:>13s}" for c in CLASSES))
    for load in args.presets:
        for tyre in TYRES:
            cells = []
            for cls in CLASSES:
                v = [
                    r["dlc_rear_left"]
                    for r in rows
                    if (r["preset"], r["tyres"], r["iso_class"]) == (load, tyre, cls)
                ]
                cells.append(f"{np.mean(v):.3f}+-{np.std(v):.3f}")
            print(f"{load:9s} {tyre:15s} " + " ".join(f"{c:>13s}" for c in cells))


if __name__ == "__main__":
    main()
