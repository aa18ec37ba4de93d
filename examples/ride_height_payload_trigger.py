"""Does the dock trigger per payload, fitted on training routes, generalise? (``RideHeight-v1``)

The privileged labels of ``examples/dock_teacher_labels.py`` (48 training routes, each
driven with the dock commanded from each of 10 distances) show a gain of about 0.5 ct per
route for the best distance per route over the best single one. By payload the labels
favour 300 m for the laden and the unladen truck and 150 m for the part load, and
leave-one-out over the training routes keeps that choice (in 47 of 48 fits). A rule
that reads the payload (the bellows pressure tells it) could apply it. This script
fits that per-payload trigger on the labels (training routes only), drives the tuned
single trigger and the per-payload one on validation and test routes, and reports the
paired difference per route with a bootstrap 95 % interval.

Each distance is driven on every route of a set and the per-payload rule is composed
from those runs: the sub-envs of the vector env are independent trucks (a route's run
does not depend on the others'), so this equals driving the rule itself.

Run (about 2 min on 2 cores)::

    python examples/ride_height_payload_trigger.py --out results/ride_height/payload_trigger.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from truckroad_sim.env.evaluate import bootstrap_mean, dock_returns
from truckroad_sim.env.routes import frozen_route, route_set
from truckroad_sim.env.tune import tuned_params
from truckroad_sim.io import atomic_write_json
from truckroad_sim.provenance import provenance

LABELS = Path(__file__).resolve().parents[1] / "results/ride_height/dock_teacher_labels.json"


def per_payload_trigger(labels: dict) -> dict[str, float]:
    """The distance [m] with the best mean return per payload over the labelled routes."""
    dist = np.array(labels["distances_m"])
    groups: dict[str, list[list[float]]] = {}
    for name, r in labels["routes"].items():
        groups.setdefault(frozen_route(name).payload, []).append(r["returns"])
    return {p: float(dist[np.mean(v, axis=0).argmax()]) for p, v in sorted(groups.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--splits", nargs="+", default=["validation", "test"])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    trigger = per_payload_trigger(json.loads(LABELS.read_text()))
    tuned = tuned_params("dock_approach")
    single = float(tuned["dock_distance"])
    if tuned["dock_speed"] != 30.0:  # dock_returns' rule commands the dock at any speed
        raise SystemExit(f"tuned dock_approach {tuned} is not a trigger at any speed")
    out: dict = {"trigger_per_payload_m": trigger, "tuned": tuned, "splits": {}}
    for split in args.splits:
        specs = route_set(split)
        returns = {
            f"{d:g}": dock_returns(
                d, specs, 0, nthread=args.threads, version="v1", decision_period=1.0
            )
            for d in sorted({single, *trigger.values()})
        }
        payloads = [s.payload for s in specs]
        rule = [returns[f"{trigger[p]:g}"][i] for i, p in enumerate(payloads)]
        diff = np.array(rule) - np.array(returns[f"{single:g}"])
        mean, lo, hi = bootstrap_mean(diff, np.random.default_rng(0))
        res = {
            "routes": [s.name for s in specs],
            "payloads": payloads,
            "returns": returns,
            "per_payload_rule": rule,
            "mean_tuned": float(np.mean(returns[f"{single:g}"])),
            "mean_per_payload": float(np.mean(rule)),
            "difference": mean,
            "difference_ci": [lo, hi],
        }
        out["splits"][split] = res
        print(
            f"{split} ({len(specs)} routes): tuned {single:g} m {res['mean_tuned']:.2f}, per "
            f"payload {res['mean_per_payload']:.2f} ct per route; difference "
            f"{mean:+.2f} [{lo:+.2f}, {hi:+.2f}]"
        )
    out["provenance"] = provenance(script="examples/ride_height_payload_trigger.py", seed=0)
    atomic_write_json(args.out, out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
