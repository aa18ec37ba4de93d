"""Regenerate ``results/ride_height/``: the tuned rule baselines, the shipped agents and
the clairvoyant bound on the 40 frozen v1 test routes, for ``RideHeight-v1`` and
``RideHeightPreview-v1``.

The v1 variant is exactly ``truckroad env evaluate --version v1 --tuned --bound --policy
<agent> ... --json results/ride_height/v1.json`` (seed 0, the default v1 policies: fixed
normal, -40 mm and +40 mm, the three tuned rules, ``dock_at_stop`` and the tuned
``dock_approach``, and the variant's three shipped agents, :data:`AGENTS`); the preview
variant the same with ``--preview`` and without ``--bound``: it takes v1's bound
(:data:`BOUND_VARIANT`; the preview changes only what a policy sees), its violations
checked against its own runs. Then ``summary.json`` and ``summary.csv`` are written from
both JSON files: per variant and policy the mean return per route with its 95 %
bootstrap interval, each cost per 100 km, the bound's gain over the best baseline and the
best agent's difference to it (paired bootstrap over routes), with provenance. Run::

    python examples/ride_height_results.py --variant v1 --variant preview --force

(about 30-40 min on 2 cores, most of it the bound), or the variants as two processes
at once (``--threads 1`` each, v1 first: the preview's summary needs its bound), then
``python examples/ride_height_results.py`` for the summary only.

A variant whose JSON exists is kept (``--force`` drives it again).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

import numpy as np

from truckroad_sim.cli import env as cli_env
from truckroad_sim.env.bound import violations
from truckroad_sim.env.evaluate import bootstrap_mean
from truckroad_sim.io import atomic_write_json, atomic_write_text
from truckroad_sim.provenance import provenance
from truckroad_sim.validation.summary import code_commit

OUT = Path(__file__).resolve().parents[1] / "results" / "ride_height"
VARIANTS = {"v1": [], "preview": ["--preview"]}
#: The shipped agents (``truckroad_sim/env/policies``) evaluated with each variant.
AGENTS = {
    "v1": [f"v1-ppo-s{s}" for s in range(3)],
    "preview": [f"preview-ppo-s{s}" for s in range(3)],
}


#: The variant whose run computes the clairvoyant bound: the preview changes only what a
#: policy sees (the physics, routes and costs are v1's, and neither the baselines nor
#: the bound read the preview), so Preview-v1's bound is v1's, computed once.
BOUND_VARIANT = "v1"


def run_variant(name: str, threads: int) -> list[str]:
    bound = ["--bound"] if name == BOUND_VARIANT else []
    argv = ["env", "evaluate", "--version", "v1", *VARIANTS[name], "--tuned", *bound]
    for agent in AGENTS[name]:
        argv += ["--policy", agent]
    argv += ["--threads", str(threads), "--json", str(OUT / f"{name}.json")]
    parser = argparse.ArgumentParser()
    cli_env.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    args.func(args)
    root = OUT.parents[1]
    return ["truckroad", *argv[:-1], str((OUT / f"{name}.json").relative_to(root))]


def _with_bound_of(data: dict, variant: str) -> dict:
    """``data`` with the bound of ``variant``'s run, its violations checked against
    ``data``'s own runs (a run above the bound's return on its route)."""
    ref = json.loads((OUT / f"{variant}.json").read_text())
    bound = dict(ref["bound"])
    runs = ((r["policy"], r["route"], r["reward"]) for r in data["runs"])
    bound["violations"] = violations(bound["routes"], bound["returns"], runs)
    bound["from_variant"] = variant
    rows = [r for r in data["summary"] if r["policy"] != "clairvoyant_bound"]
    rows += [r for r in ref["summary"] if r["policy"] == "clairvoyant_bound"]
    return {**data, "summary": rows, "bound": bound}


def summary(commands: dict[str, list[str]]) -> None:
    rows = []
    gains = {}
    for name in VARIANTS:
        path = OUT / f"{name}.json"
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        runs = data["runs"]
        if "bound" not in data:
            data = _with_bound_of(data, BOUND_VARIANT)
        routes = data["bound"]["routes"]
        km = {}
        costs: dict[str, dict[str, float]] = {}
        per_route: dict[str, dict[str, float]] = {}
        for r in runs:
            p = r["policy"]
            km[p] = km.get(p, 0.0) + r["distance"] / 1e3
            per_route.setdefault(p, {})[r["route"]] = r["reward"]
            acc = costs.setdefault(p, {})
            for k, v in r["totals"].items():
                if k.startswith("cost_"):
                    acc[k] = acc.get(k, 0.0) + v
        for s in data["summary"]:
            p = s["policy"]
            row = {"variant": name, "policy": p, "routes": s["runs"]}
            row["return"], (row["return_lo"], row["return_hi"]) = s["return"], s["return_ci"]
            for k, v in sorted(costs.get(p, {}).items()):
                row[f"{k}_per_100km"] = v / km[p] * 100.0
            rows.append(row)
        bound = np.array(data["bound"]["returns"])
        means = {p: float(np.mean(list(v.values()))) for p, v in per_route.items()}
        mean = means.__getitem__
        agents = [p for p in per_route if p in AGENTS[name]]
        best = max((p for p in per_route if p not in agents), key=mean)
        base = np.array([per_route[best][r] for r in routes])
        diff = bound - base
        m, lo, hi = bootstrap_mean(diff, np.random.default_rng(0))
        agent_row: dict[str, object] = {}
        if agents:
            top = max(agents, key=mean)
            d_a = np.array([per_route[top][r] for r in routes]) - base
            am, alo, ahi = bootstrap_mean(d_a, np.random.default_rng(0))
            agent_row = {
                "best_agent": top,
                "agent_minus_best_baseline": am,
                "ci": [alo, ahi],
                "beats_best_baseline": bool(alo > 0),
                "gap_to_bound_closed": am / m if m > 0 else None,
            }
        gains[name] = {
            "best_baseline": best,
            "bound_minus_best": m,
            "ci": [lo, hi],
            "routes_won_by_dp_or_splice": int(
                sum(c.startswith(("dp:", "splice")) for c in data["bound"]["choice"])
            ),
            "choice_counts": {
                c: data["bound"]["choice"].count(c) for c in sorted(set(data["bound"]["choice"]))
            },
            "violations": data["bound"]["violations"],
            "agents": agent_row,
        }
    keys = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(OUT / "summary.csv", buf.getvalue())
    meta = provenance(
        commit=code_commit()["commit"],
        seed=0,
        routes="v1-test (40)",
        commands=commands,
        script="examples/ride_height_results.py",
    )
    atomic_write_json(OUT / "summary.json", {"provenance": meta, "rows": rows, "bound": gains})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=tuple(VARIANTS), action="append", default=[])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    cmds_path = OUT / "commands.json"
    commands = json.loads(cmds_path.read_text()) if cmds_path.exists() else {}
    for name, cmd in commands.items():  # paths relative to the repository
        commands[name] = [c.replace(str(OUT.parents[1]) + "/", "") for c in cmd]
    # the bound's variant first: the others take its bound
    for name in sorted(args.variant, key=lambda n: n != BOUND_VARIANT):
        if (OUT / f"{name}.json").exists() and not args.force:
            print(f"{name}: kept {OUT / f'{name}.json'} (--force to drive again)")
            continue
        cmd = run_variant(name, args.threads)
        # re-read: another process may have driven the other variant meanwhile
        commands = json.loads(cmds_path.read_text()) if cmds_path.exists() else {}
        commands[name] = cmd
        atomic_write_json(cmds_path, commands)
    summary(commands)
    print(f"wrote {OUT / 'summary.json'} and {OUT / 'summary.csv'}")


if __name__ == "__main__":
    main()
