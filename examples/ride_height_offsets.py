"""Does a driving-level offset on top of the tuned dock rule generalise? (``RideHeight-v1``)

The clairvoyant bound beats the tuned ``dock_approach`` rule by about 0.4 ct per test route
(``results/ride_height/summary.json``), and picking the best dock trigger per route gains
about 0.5 ct per route on training routes (``dock_teacher_labels.json``). This script asks
whether a simple causal rule takes part of that: the tuned dock trigger, with the level
held ``offset`` [mm] off normal while driving (continuous action, the range of
``RideHeight-v1``'s ``action_type="continuous"``). It drives each offset on a frozen route
set and reports, in euro cents per route: the mean return per offset, per payload group,
the best single offset, the best offset per payload group (a pressure-gated rule could
apply it) and the best offset per route (clairvoyant: chosen after the fact).

``--hold-by-mode`` runs the same with the env's ``ecu_hold_by_mode`` (the ECU at
standstill waits only its standstill hold after a correction decided while driving).

If an offset won on one route set but lost on another, what the per-route choice gains is
route-specific, not something the payload or the dock explains. Nothing here is tuned on
the test set; the training and validation sets are the ones ``tune`` and
``train_ride_height`` use.

Run (about 9 s per offset on the 16 validation routes, 2 cores; 35 s on 64 training
routes)::

    python examples/ride_height_offsets.py --routes v1-validation --offsets -20 -10 0 10 20
    python examples/ride_height_offsets.py --routes v1-train --count 64 --offsets 0 5 10
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from truckroad_sim.env.baselines import Policy
from truckroad_sim.env.evaluate import route_names, run_policy
from truckroad_sim.env.routes import frozen_route
from truckroad_sim.env.tune import tuned_params
from truckroad_sim.env.vector import RideHeightVectorEnv
from truckroad_sim.io import atomic_write_json
from truckroad_sim.provenance import provenance


class OffsetDock(Policy):
    """Continuous-action rule: ``offset`` [m] off normal while driving, the dock height
    once the ``dock_approach`` baseline's trigger (``Policy.with_dock``: within
    ``dock_distance`` [m] of the dock at no more than ``dock_speed`` [m/s], latched) has
    fired."""

    def __init__(
        self, env: RideHeightVectorEnv, offset: float, dock_distance: float, dock_speed: float
    ) -> None:
        super().__init__(env.level_values, env.feature_names)
        self.set_dock(dock_distance, dock_speed)
        self.lo, self.hi = env.level_span
        self.offset = offset
        self.name = f"offset_dock_{offset * 1e3:+g}mm"

    def __call__(self, obs: np.ndarray, info: dict, first: np.ndarray) -> np.ndarray:
        docked = self.with_dock(np.zeros(obs.shape[0], np.int64), obs, first) == self.dock
        target = np.where(docked, self.feature(obs, "dock_height") * 1e-3, self.offset)  # [m]
        a = 2.0 * (target - self.lo) / (self.hi - self.lo) - 1.0  # the action's linear map
        return a[:, None].astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", default="v1-validation", help="v1-train or v1-validation")
    ap.add_argument("--count", type=int, default=None, help="first N routes of the set")
    ap.add_argument(
        "--offsets",
        type=float,
        nargs="+",
        default=[-20, -10, 0, 10, 20],
        help="driving offsets [mm]",
    )
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--hold-by-mode",
        action="store_true",
        help="the env's ecu_hold_by_mode (the ECU's standstill hold at standstill)",
    )
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    args = ap.parse_args()
    if args.routes == "v1-test":
        raise SystemExit("--routes v1-test: this what-if compares rules; use train or validation")
    names = list(route_names(args.routes, args.count))
    kw = {"version": "v1", "action_type": "continuous", "ecu_hold_by_mode": args.hold_by_mode}
    probe = RideHeightVectorEnv(1, nthread=1, **kw)
    dock = tuned_params("dock_approach")
    returns: dict[float, list[float]] = {}
    for off in args.offsets:
        pol = OffsetDock(probe, off * 1e-3, dock["dock_distance"], dock["dock_speed"])
        got = run_policy(pol, names, 0, name=pol.name, nthread=args.threads, **kw)
        returns[off] = [r.reward for r in got]
        print(f"offset {off:+g} mm: {np.mean(returns[off]):.3f} ct per route", flush=True)
    probe.close()
    offs = list(returns)
    r = np.array([returns[o] for o in offs])  # (offsets, routes)
    payload = [frozen_route(n).payload for n in names]
    groups = {}
    for p in sorted(set(payload)):
        m = np.array([q == p for q in payload])
        means = r[:, m].mean(axis=1)
        groups[p] = {
            "routes": int(m.sum()),
            "mean_per_offset": means.tolist(),
            "best_offset_mm": offs[int(np.argmax(means))],
        }
        print(
            f"{p} ({m.sum()} routes): "
            + ", ".join(f"{o:+g} mm {v:.2f}" for o, v in zip(offs, means, strict=True))
        )
    best_single = float(r.mean(axis=1).max())
    grouped = float(
        np.mean([r[offs.index(groups[p]["best_offset_mm"]), i] for i, p in enumerate(payload)])
    )
    per_route = float(r.max(axis=0).mean())
    print(
        f"{len(names)} routes of {args.routes}: best single offset "
        f"{offs[int(np.argmax(r.mean(axis=1)))]:+g} mm {best_single:.3f}, best per payload "
        f"{grouped:.3f}, best per route (after the fact) {per_route:.3f} ct per route"
    )
    if args.json is not None:
        atomic_write_json(
            args.json,
            {
                "provenance": {
                    **provenance(),
                    "script": "examples/ride_height_offsets.py",
                    "routes": f"{args.routes} ({len(names)})",
                    "ecu_hold_by_mode": args.hold_by_mode,
                },
                "dock_trigger": dock,
                "offsets_mm": offs,
                "routes": names,
                "payload": payload,
                "returns": {f"{o:g}": v for o, v in returns.items()},
                "groups": groups,
                "best_single": best_single,
                "best_per_payload": grouped,
                "best_per_route": per_route,
            },
        )


if __name__ == "__main__":
    main()
