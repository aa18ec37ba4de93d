"""``truckroad run SCENARIO``: the main job on a scenario.

For now the road stage: generate the route, classify it as a whole and segment
by segment, and write the profile (NPZ and OpenCRG), the PSD and profile plots and
a JSON summary with provenance. Later stages extend the same command.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from truckroad_sim.io import atomic_write_json

__all__ = ["register", "run_road_stage"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` command."""
    p = sub.add_parser(
        "run",
        help="run the main job on a scenario (bundled name or file)",
        description="Run a scenario end to end and write its outputs.",
    )
    p.add_argument("scenario", help="scenario file or bundled name (see 'truckroad scenarios')")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("out"),
        help="output folder (default ./out); results go to OUTPUT/<scenario name>/",
    )
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.set_defaults(func=_run)
    ls = sub.add_parser("scenarios", help="list the bundled scenarios")
    ls.set_defaults(func=_list)


def _list(args: argparse.Namespace) -> int:
    from truckroad_sim.resources import list_scenarios
    from truckroad_sim.scenario import load_scenario

    for name in list_scenarios():
        print(f"{name:24s} {load_scenario(name).description}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from truckroad_sim.scenario import load_scenario

    sc = load_scenario(args.scenario)
    out = args.output / sc.name
    run_road_stage(sc, out, sc.seed if args.seed is None else args.seed)
    return 0


def run_road_stage(scenario, out: Path, seed: int) -> dict:
    """Generate, classify, plot and export the scenario's road into ``out``.

    Returns
    -------
    dict
        The JSON summary that was written to ``out/road_summary.json``.
    """
    from truckroad_sim.cli.road import _psd, _save_figure
    from truckroad_sim.road import classify, generate
    from truckroad_sim.road.plot import plot_profile
    from truckroad_sim.road.profile import provenance

    t0 = time.perf_counter()
    spec = scenario.road
    print(f"[1/4] generating {spec.length:.0f} m, {len(spec.segments)} segments, seed {seed}")
    road = generate(spec, seed)
    road.save(out / "road.npz")
    road.save(out / "road.crg")
    print(f"[2/4] classifying the route and each segment ({time.perf_counter() - t0:.2f} s)")
    whole = classify(road, layer="base")
    bounds = spec.boundaries
    rows = []
    for i, seg in enumerate(spec.segments):
        # classify away from the crossfades, on the base road (events are a separate layer)
        margin = spec.transition / 2 if len(spec.segments) > 1 else 0.0
        part = road.slice(
            bounds[i] + (margin if i else 0.0),
            bounds[i + 1] - (margin if i < len(spec.segments) - 1 else 0.0),
        )
        res = classify(part, layer="base")
        rows.append(
            {
                "segment": i,
                "start_m": float(bounds[i]),
                "end_m": float(bounds[i + 1]),
                "requested": seg.spectrum.label,
                "requested_gd_n0_m3": seg.spectrum.gd_n0,
                "iso_class": res.iso_class,
                "gd_n0_m3": res.gd_n0,
                "error_db": 10.0 * __import__("math").log10(res.gd_n0 / seg.spectrum.gd_n0),
                "warnings": list(res.warnings),
            }
        )
        print(
            f"      segment {i}: {bounds[i]:6.0f}-{bounds[i + 1]:6.0f} m  requested "
            f"{seg.spectrum.label:10s} -> class {res.iso_class}, Gd(n0) {res.gd_n0 * 1e6:8.1f}e-6 "
            f"m^3 ({rows[-1]['error_db']:+.2f} dB)"
        )
    with_events = classify(road, layer="total")
    print(f"[3/4] plots ({time.perf_counter() - t0:.2f} s)")
    _save_figure(
        lambda ax: _psd(ax, whole, f"{scenario.name} (whole route, base road)"),
        out / "road_psd.png",
    )
    _save_figure(lambda ax: plot_profile(road, ax), out / "road_profile.png", size=(10.0, 3.5))
    summary = {
        "scenario": scenario.name,
        "description": scenario.description,
        "seed": seed,
        "length_m": spec.length,
        "whole_route_base": whole.to_dict(),
        "whole_route_with_events": {
            "iso_class": with_events.iso_class,
            "gd_n0_m3": with_events.gd_n0,
        },
        "segments": rows,
        "provenance": provenance(),
        "files": ["road.npz", "road.crg", "road_psd.png", "road_profile.png"],
    }
    atomic_write_json(out / "road_summary.json", summary)
    print(
        f"[4/4] wrote {out}/road.npz, road.crg, road_psd.png, road_profile.png, "
        f"road_summary.json ({time.perf_counter() - t0:.2f} s)"
    )
    return summary
