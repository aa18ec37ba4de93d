"""``truckroad env ...``: the ride-height environment from the command line.

``truckroad env evaluate``  baselines on the frozen held-out routes (table, JSON, Pareto plot)
``truckroad env routes``    list the named frozen routes
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``env`` command group."""
    p = sub.add_parser(
        "env",
        help="the Gymnasium ride-height environment: evaluate baselines, list routes",
        description="TruckRoad/RideHeight-v0: choose the ride height from what the ECU sees.",
    )
    esub = p.add_subparsers(dest="env_command", metavar="ACTION", required=True)
    ev = esub.add_parser(
        "evaluate",
        help="run baselines on frozen held-out routes; aero energy saved and bump-stop hits "
        "per 100 km",
    )
    ev.add_argument(
        "--policies",
        default="fixed_normal,fixed_lowest,speed_rule,speed_rule_inhibited,oracle,random",
        help="comma-separated baseline names",
    )
    ev.add_argument(
        "--routes", default="test", help="comma-separated frozen route names, or 'test' (all)"
    )
    ev.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    ev.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: all CPUs)")
    ev.add_argument(
        "--drag-per-10mm", type=float, default=0.0025, help="drag change per 10 mm (0.0025)"
    )
    ev.add_argument("--json", type=Path, help="write per-run results and the summary as JSON")
    ev.add_argument("--plot", type=Path, help="write the Pareto plot (PNG)")
    ev.set_defaults(func=_evaluate)
    rt = esub.add_parser("routes", help="list the named frozen routes")
    rt.set_defaults(func=_routes)


def _evaluate(args: argparse.Namespace) -> int:
    from truckroad_sim.env.evaluate import (
        TEST_ROUTES,
        evaluate,
        format_table,
        pareto_plot,
        results_as_dicts,
        summarise,
    )

    routes = TEST_ROUTES if args.routes == "test" else tuple(args.routes.split(","))
    seeds = tuple(int(s) for s in args.seeds.split(","))
    policies = tuple(args.policies.split(","))
    res = evaluate(policies, routes, seeds, nthread=args.threads, drag_per_10mm=args.drag_per_10mm)
    rows = summarise(res)
    print(format_table(rows))
    if args.json:
        args.json.write_text(json.dumps({"summary": rows, "runs": results_as_dicts(res)}, indent=1))
    if args.plot:
        pareto_plot(rows, str(args.plot))
    return 0


def _routes(args: argparse.Namespace) -> int:
    from truckroad_sim.env.routes import FROZEN_ROUTES

    for name, spec in FROZEN_ROUTES.items():
        segs = " ".join(f"{c}@{v * 3.6:.0f}km/h:{L:.0f}m" for L, c, v in spec.segments)
        print(f"{name:9s} {spec.payload:10s} {spec.length / 1e3:4.1f} km  {segs}")
    return 0
