"""``truckroad env ...``: the ride-height environments from the command line.

``truckroad env evaluate``  baselines, saved agents and the clairvoyant bound on frozen routes
``truckroad env tune``      grid-search the rule baselines on the v1 validation routes
``truckroad env routes``    list the named frozen routes
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from truckroad_sim.cli import seed_arg

__all__ = ["register"]

_V0_POLICIES = "fixed_normal,fixed_lowest,speed_rule,speed_rule_inhibited,oracle,random"
_V1_POLICIES = (
    "fixed_normal,fixed_lowest,fixed_highest,speed_rule,speed_rule_inhibited,level_roughness_rule,"
    "dock_at_stop,dock_approach"
)


def _seeds(text: str) -> tuple[int, ...]:
    """``--seeds``: comma-separated seeds (:func:`~truckroad_sim.cli.seed_arg` each)."""
    try:
        return tuple(seed_arg(x) for x in text.split(","))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give comma-separated whole numbers >= 0, e.g. 0,1,2"
        ) from None


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``env`` command group."""
    p = sub.add_parser(
        "env",
        help="the Gymnasium ride-height environments: evaluate, tune, list routes",
        description="TruckRoad/RideHeight-v0/-v1: choose the ride height from what the ECU sees.",
    )
    esub = p.add_subparsers(dest="env_command", metavar="ACTION", required=True)
    ev = esub.add_parser(
        "evaluate",
        help="run baselines, saved agents and the clairvoyant bound on frozen routes; "
        "return per route with its 95 %% interval, costs per 100 km",
    )
    ev.add_argument("--version", choices=("v0", "v1"), default="v0", help="env version")
    ev.add_argument(
        "--preview", action="store_true", help="v1 with the road preview (RideHeightPreview-v1)"
    )
    ev.add_argument(
        "--policies",
        default=None,
        help=f"comma-separated baseline names ('' for none; default v0: {_V0_POLICIES}; "
        f"v1: {_V1_POLICIES})",
    )
    ev.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="PATH",
        help="a saved agent directory (or a shipped agent's name); repeatable",
    )
    ev.add_argument(
        "--routes",
        default=None,
        help="comma-separated frozen route names, a set: test (v0), v1-test, "
        "v1-validation, v1-train, or a .json/.toml route file (see 'env routes --save'; "
        "default: the version's test set)",
    )
    ev.add_argument("--count", type=int, default=None, help="use only the first N routes")
    ev.add_argument(
        "--seeds", type=_seeds, default=(0,), help="comma-separated seeds, >= 0 (default 0)"
    )
    ev.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: all CPUs)")
    ev.add_argument(
        "--tuned", action="store_true", help="use the tuned thresholds of env.tune.TUNED"
    )
    ev.add_argument("--bound", action="store_true", help="also compute the clairvoyant bound (DP)")
    ev.add_argument(
        "--drag-per-10mm", type=float, default=0.0025, help="drag change per 10 mm (0.0025)"
    )
    ev.add_argument("--json", type=Path, help="write per-run results and the summary as JSON")
    ev.add_argument("--plot", type=Path, help="write the Pareto plot (PNG, v0 rates)")
    ev.add_argument("--quiet", action="store_true", help="no progress output on stderr")
    ev.set_defaults(func=_evaluate)
    tu = esub.add_parser("tune", help="grid-search the rule baselines on v1 validation routes")
    tu.add_argument(
        "--count", type=int, default=None, help="validation routes used (default: all 16)"
    )
    tu.add_argument("--threads", type=int, default=0, help="MuJoCo threads (0: all CPUs)")
    tu.add_argument(
        "--rules", default=None, help="comma-separated rules to tune (default: every grid)"
    )
    tu.add_argument(
        "--json",
        type=Path,
        help="scores of every grid point; read first if it exists (resume), rewritten after "
        "each point",
    )
    tu.set_defaults(func=_tune)
    rt = esub.add_parser("routes", help="list the named frozen routes")
    rt.add_argument(
        "--set", default=None, help="a v1 set: v1-train, v1-validation or v1-test (default v0)"
    )
    rt.add_argument(
        "--save",
        type=Path,
        metavar="FILE",
        help="also write the listed routes as JSON (a template for 'env evaluate --routes')",
    )
    rt.set_defaults(func=_routes)


def _evaluate(args: argparse.Namespace) -> int:
    from truckroad_sim.env.evaluate import (
        ProgressPrinter,
        compare,
        evaluate,
        format_table,
        pareto_plot,
        results_as_dicts,
        run_policy,
        summarise,
    )
    from truckroad_sim.io import check_output_file

    for option in ("json", "plot"):
        if getattr(args, option) is not None:  # before the evaluation, which can take hours
            check_output_file(getattr(args, option), "--" + option)
    kw: dict = {"version": args.version, "drag_per_10mm": args.drag_per_10mm}
    if args.preview:
        if args.version != "v1":
            raise SystemExit("truckroad env evaluate: --preview needs --version v1")
        kw.update(preview_range=30.0, preview_points=20)
    default_set = "test" if args.version == "v0" else "v1-test"
    which = args.routes or default_set
    routes = _route_arg(which, args.count)
    seeds = args.seeds
    spec = args.policies
    if spec is None:
        spec = _V0_POLICIES if args.version == "v0" else _V1_POLICIES
    policies = tuple(p for p in spec.split(",") if p)
    params = {}
    if args.tuned:
        from truckroad_sim.env.tune import tuned_params

        params = {p: tuned_params(p) for p in policies}
    runs = len(policies) * len(seeds) + len(args.policy) * len(seeds) + (9 if args.bound else 0)
    prog = None if args.quiet else ProgressPrinter(sys.stderr, runs)
    res = evaluate(
        policies, routes, seeds, nthread=args.threads, progress=prog, params=params,
        trace=args.bound, **kw,
    )  # fmt: skip
    for path in args.policy:
        from truckroad_sim.env.agents import load_agent

        agent = load_agent(path)
        akw = {**kw, **agent.env_kwargs}
        for s in seeds:
            cb = None if prog is None else (lambda d, t, n=agent.name: prog(n, d, t))
            res += run_policy(
                agent, routes, s, name=agent.name, nthread=args.threads, progress=cb, **akw
            )
    rows = summarise(res)
    bound = None
    if args.bound:
        from truckroad_sim.env.bound import clairvoyant_bound

        # the baselines' runs of the first seed are candidates (their realised schedules)
        cands = [r for r in res if r.seed == seeds[0] and r.trace is not None]
        bound = clairvoyant_bound(
            routes, seed=seeds[0], nthread=args.threads, progress=prog, traces=cands, **kw
        )
        import numpy as np

        from truckroad_sim.env.evaluate import bootstrap_mean

        m, lo, hi = bootstrap_mean(bound.returns, np.random.default_rng(0))
        rows.append(
            {
                "policy": "clairvoyant_bound",
                "runs": len(routes),
                "km": float("nan"),
                "return": m,
                "return_ci": (lo, hi),
            }
        )
    print(f"{len(routes)} routes ({which}), seeds {','.join(map(str, seeds))}, env {kw}")
    print(format_table([r for r in rows if r["policy"] != "clairvoyant_bound"]))
    if bound is not None:
        r = rows[-1]
        print(
            f"clairvoyant bound: mean return {r['return']:.2f} "
            f"[{r['return_ci'][0]:.2f}, {r['return_ci'][1]:.2f}] per route"
        )
    ranked = sorted(
        (r for r in rows if r["policy"] != "clairvoyant_bound"), key=lambda r: -r["return"]
    )
    if len(ranked) >= 2:
        c = compare(res, ranked[0]["policy"], ranked[1]["policy"])
        print(
            f"best - next: {c['a']} - {c['b']} = {c['diff']:.3f} "
            f"[{c['lo']:.3f}, {c['hi']:.3f}] per route (paired bootstrap, {c['routes']} routes)"
        )
    if args.json:
        from truckroad_sim.io import atomic_write_text

        payload = {"summary": rows, "runs": results_as_dicts(res)}
        if bound is not None:
            payload["bound"] = {
                "routes": list(bound.routes),
                "returns": bound.returns.tolist(),
                "candidates": list(bound.candidates),
                "scores": bound.scores.tolist(),
                "dp_predicted": bound.dp_predicted.tolist(),
                "choice": list(bound.choice),
                "violations": bound.check(res),
            }
        atomic_write_text(args.json, json.dumps(payload, indent=1, default=str))
    if args.plot:
        pareto_plot([r for r in rows if "hits_per_100km" in r], str(args.plot))
    return 0


def _tune(args: argparse.Namespace) -> int:
    from truckroad_sim.env.evaluate import ProgressPrinter, route_names
    from truckroad_sim.env.tune import GRIDS, format_tuned, tune

    routes = route_names("v1-validation", args.count)
    names = tuple(args.rules.split(",")) if args.rules else tuple(GRIDS)
    unknown = [n for n in names if n not in GRIDS]
    if unknown:
        raise SystemExit(f"truckroad env tune: --rules {unknown}: known {', '.join(GRIDS)}")
    prog = ProgressPrinter(sys.stderr, 1 + sum(len(GRIDS[n]) for n in names))
    out = tune(names, routes=routes, nthread=args.threads, progress=prog, resume=args.json)
    print(f"fixed_normal: return {out['fixed_normal']:.3f} per route")
    for name in names:
        r = out[name]
        print(f"{name}: best {r['best']} return {r['return']:.3f} per route")
        for params, score in r["grid"]:
            print(f"    {score:10.3f}  {params}")
    print("\n# env/tune.py, regenerated:")
    print(format_tuned(out, names))
    return 0


def _route_arg(which: str, count: int | None) -> tuple:
    """Routes of ``--routes``: a set's names, a route file's specs or frozen names."""
    from truckroad_sim.env.evaluate import route_names
    from truckroad_sim.env.routes import frozen_route, load_routes

    if count is not None and count < 1:
        raise ValueError(f"--count {count}: give at least 1 route")
    if which in ("test", "v1-test", "v1-validation", "v1-train"):
        return route_names(which, count)
    if Path(which).suffix.lower() in (".json", ".toml"):
        return load_routes(which)[:count]
    names = tuple(n.strip() for n in which.split(",") if n.strip())
    if not names:
        raise ValueError(f"--routes {which!r}: no route names")
    for n in names:
        try:
            frozen_route(n)
        except KeyError as e:
            raise ValueError(f"--routes: {e.args[0]}; or give a .json/.toml route file") from None
    return names[:count]


def _routes(args: argparse.Namespace) -> int:
    from truckroad_sim.env.routes import FROZEN_ROUTES, route_set, save_routes

    if args.set:
        if not args.set.startswith("v1-") or args.set[3:] not in ("train", "validation", "test"):
            raise ValueError(
                f"truckroad env routes: --set {args.set!r}: use v1-train, v1-validation or v1-test"
            )
        specs = route_set(args.set[3:])
        for spec in specs:
            ev = ",".join(e[1] for e in spec.events) or "-"
            cls = "".join(s[1] for s in spec.segments)
            sp = " ".join(f"{v * 3.6:.0f}" for _, v in spec.speeds)
            print(
                f"{spec.name:16s} {spec.payload:10s} {spec.length / 1e3:4.1f} km  classes {cls}"
                f"  km/h {sp}  stops {len(spec.stops)}  events {ev}"
            )
    else:
        specs = tuple(FROZEN_ROUTES.values())
        for spec in specs:
            segs = " ".join(f"{c}@{v * 3.6:.0f}km/h:{L:.0f}m" for L, c, v in spec.segments)
            print(f"{spec.name:9s} {spec.payload:10s} {spec.length / 1e3:4.1f} km  {segs}")
    if args.save is not None:
        from truckroad_sim.provenance import provenance

        save_routes(args.save, specs, provenance(script="truckroad env routes"))
        print(f"wrote {len(specs)} routes to {args.save}")
    return 0
