"""Label training routes with their best dock trigger: the privileged teacher of
``examples/train_ride_height.py --teacher-labels``.

For each of the first ``--routes`` frozen v1 training routes (never validation or test),
the normal level with the dock commanded from ``D`` metres before the dock is driven for
every ``D`` of ``--distances``; the distance with the best return is that route's label.
The teacher knows each route's outcome in advance (it is clairvoyant, as the bound is);
a student that imitates it sees only the causal observation, so it must learn the dock
lead from what it can observe (dock height and distance, speed, payload via the bellows
pressure). Writes ``OUT`` (JSON: per route the label and every distance's return, with
provenance). The labels hold for Preview-v1 too: its physics and costs are v1's, and
the dock rule reads no preview. Run (about 10 min on 2 cores for 48 routes and 10 distances)::

    python examples/dock_teacher_labels.py --routes 48 --out runs/dock_labels.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from truckroad_sim.env.evaluate import dock_returns
from truckroad_sim.env.routes import route_set
from truckroad_sim.io import atomic_write_json
from truckroad_sim.provenance import provenance

DISTANCES = (0.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0, 450.0, 650.0, 1000.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", type=int, default=48)
    ap.add_argument("--distances", type=float, nargs="+", default=list(DISTANCES))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    specs = route_set("train")[: args.routes]
    returns = {}
    for d in args.distances:
        # the dock rule of the baselines; a distance of 0: on arrival (2 m, 0.5 m/s)
        returns[d] = dock_returns(
            d, specs, 0, nthread=args.threads, version="v1", decision_period=1.0
        )
        print(f"D = {d:g} m: mean return {np.mean(returns[d]):.3f} ct per route", flush=True)
    table = np.array([returns[d] for d in args.distances])  # (distances, routes)
    best = np.array(args.distances)[np.argmax(table, axis=0)]
    out = {
        "provenance": provenance(script="examples/dock_teacher_labels.py", seed=0),
        "distances_m": list(args.distances),
        "routes": {
            s.name: {"label_m": float(best[j]), "returns": table[:, j].tolist()}
            for j, s in enumerate(specs)
        },
        "mean_return_best_per_route": float(table.max(axis=0).mean()),
        "mean_return_best_single": float(table.mean(axis=1).max()),
    }
    atomic_write_json(args.out, out)
    print(
        f"best per route {out['mean_return_best_per_route']:.3f}, best single distance "
        f"{out['mean_return_best_single']:.3f} ct per route; wrote {args.out}"
    )


if __name__ == "__main__":
    main()
