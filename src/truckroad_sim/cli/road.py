"""``truckroad road generate | classify | plot``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from truckroad_sim.cli import seed_arg
from truckroad_sim.figures import save_figure
from truckroad_sim.io import atomic_write_json, check_output_file

__all__ = ["default_plot_path", "register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``road`` command and its subcommands."""
    p = sub.add_parser(
        "road",
        help="generate, classify and plot ISO 8608 road profiles",
        description="ISO 8608 road profiles: generate, classify, plot.",
    )
    rs = p.add_subparsers(dest="road_command", metavar="SUBCOMMAND", required=True)

    g = rs.add_parser(
        "generate",
        help="generate a road profile",
        description="Generate a road from a scenario's [road] table or from one ISO class. "
        "The output type follows the suffix: .npz, .csv or .crg (OpenCRG); give -o "
        "several times for several files.",
    )
    src = g.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", help="scenario file or bundled scenario name")
    src.add_argument("--class", dest="iso_class", help="ISO class A..H (one segment)")
    g.add_argument("--length", type=float, default=1000.0, help="length [m] with --class (1000)")
    g.add_argument("--dx", type=float, default=0.05, help="sampling interval [m] with --class")
    g.add_argument(
        "--method",
        choices=("random", "deterministic", "shaping"),
        default="random",
        help="generation method with --class (random)",
    )
    g.add_argument(
        "--seed", type=seed_arg, help="seed (default: the scenario's, or 0 with --class)"
    )
    g.add_argument(
        "-o",
        "--output",
        action="append",
        required=True,
        type=Path,
        help="output file (.npz, .csv, .crg)",
    )
    g.set_defaults(func=_generate)

    c = rs.add_parser(
        "classify",
        help="classify a road file per ISO 8608",
        description="Welch PSD, octave/third-octave averages, w = 2 and free-w "
        "fits, class and RMS per octave band.",
    )
    c.add_argument("file", type=Path, help="road file (.npz, .csv, .crg)")
    _track_width_option(c)
    c.add_argument(
        "--track",
        choices=("left", "right", "mean"),
        default="left",
        help="wheel track to classify (left)",
    )
    c.add_argument(
        "--layer",
        choices=("total", "base"),
        default="total",
        help="total = with events (default), base = without the event layer",
    )
    c.add_argument(
        "--bands",
        choices=("octave", "third"),
        default="octave",
        help="band set of the fit (octave)",
    )
    c.add_argument("--segment-length", type=float, help="Welch segment [m] (default: auto)")
    c.add_argument("--start", type=float, help="classify from this distance [m]")
    c.add_argument("--stop", type=float, help="classify up to this distance [m]")
    c.add_argument("--json", type=Path, help="write the result as JSON")
    c.add_argument("--plot", type=Path, help="write the PSD plot (PNG, PDF, SVG)")
    c.set_defaults(func=_classify)

    pl = rs.add_parser(
        "plot",
        help="plot a road file (PSD with ISO classes, or the profile)",
        description="Plot a road file: its PSD against the ISO 8608 classes, or its profile. "
        "Without -o the image goes next to the file, as FILE_psd.png or FILE_profile.png.",
    )
    pl.add_argument("file", type=Path, help="road file (.npz, .csv, .crg)")
    _track_width_option(pl)
    pl.add_argument(
        "--kind",
        choices=("psd", "profile"),
        default="psd",
        help="psd = left-track PSD with the ISO classes (default), profile = heights over x",
    )
    pl.add_argument(
        "-o",
        "--output",
        type=Path,
        help="image file (PNG, PDF, SVG; default: next to FILE, <stem>_<kind>.png)",
    )
    pl.set_defaults(func=_plot)


def _track_width_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--track-width",
        type=float,
        help="OpenCRG files not written here: sample the tracks at v = -/+ half this [m] (1.82)",
    )


def _load(args: argparse.Namespace):
    from truckroad_sim.road import load_profile

    width = getattr(args, "track_width", None)
    if width is not None and not (width > 0 and math.isfinite(width)):
        raise ValueError(f"--track-width {width!r}: give the wheel-track spacing in metres (> 0)")
    return load_profile(args.file, track_width=width)


def _classified(args: argparse.Namespace, road, **kwargs):
    """``classify(road)`` with the file named in its errors (too short, bad segment...)."""
    from truckroad_sim.road import classify

    try:
        return classify(road, **kwargs)
    except ValueError as exc:
        raise ValueError(f"{args.file}: {exc}") from None


def _generate(args: argparse.Namespace) -> int:
    from truckroad_sim.io import ensure_output_dir
    from truckroad_sim.road import RoadSpec, generate
    from truckroad_sim.scenario import load_scenario

    for out in args.output:  # before generating: a bad -o fails at once
        if out.suffix.lower() not in (".npz", ".csv", ".crg"):
            raise ValueError(
                f"-o {out}: unknown road file type {out.suffix!r}; use .npz, .csv or .crg"
            )
        ensure_output_dir(out.parent)
    if args.scenario:
        sc = load_scenario(args.scenario)
        spec, seed = sc.road, sc.seed if args.seed is None else args.seed
    else:
        spec = RoadSpec.iso(args.iso_class, args.length, dx=args.dx, method=args.method)
        seed = 0 if args.seed is None else args.seed
    road = generate(spec, seed)
    for out in args.output:
        road.save(out)
        print(f"wrote {out} ({road.length:.0f} m, {road.n} samples, seed {road.seed})")
    return 0


def _load_part(args: argparse.Namespace):
    road = _load(args)
    if args.start is not None or args.stop is not None:
        # "is None", not "or": --start 0 / --stop 0 are positions too
        start = road.x0 if args.start is None else args.start
        stop = road.x0 + road.length if args.stop is None else args.stop
        try:
            road = road.slice(start, stop)
        except ValueError as exc:
            raise ValueError(
                f"{args.file}: --start/--stop: {exc} (the road covers {road.x0:g} .. "
                f"{road.x0 + road.length:g} m)"
            ) from None
    return road


def _classify(args: argparse.Namespace) -> int:
    from truckroad_sim.provenance import provenance

    for option in ("json", "plot"):
        if getattr(args, option) is not None:  # before any work
            check_output_file(getattr(args, option), "--" + option)
    road = _load_part(args)
    res = _classified(
        args,
        road,
        track=args.track,
        layer=args.layer,
        fit_bands=args.bands,
        segment_length=args.segment_length,
    )
    print(f"{args.file} ({args.track} track, {args.layer}):")
    print(res.summary())
    if args.json:
        out = res.to_dict() | {
            "file": str(args.file),
            "track": args.track,
            "layer": args.layer,
            "provenance": provenance(seed=road.seed),
        }
        atomic_write_json(args.json, out)
        print(f"wrote {args.json}")
    if args.plot:
        save_figure(lambda ax: psd_axes(ax, res, args.file), args.plot)
        print(f"wrote {args.plot}")
    return 0


def psd_axes(ax, res, name) -> None:
    """Draw the classified PSD ``res`` of road file ``name`` on ``ax`` (shared with ``run``)."""
    from truckroad_sim.road.plot import plot_psd

    plot_psd(res, ax, title=f"{Path(name).name}: ISO 8608 class {res.iso_class}")


def _plot(args: argparse.Namespace) -> int:
    from truckroad_sim.road.plot import plot_profile

    road = _load(args)
    output = args.output or default_plot_path(args.file, args.kind)
    if args.kind == "psd":
        res = _classified(args, road)
        save_figure(lambda ax: psd_axes(ax, res, args.file), output)
    else:
        save_figure(lambda ax: plot_profile(road, ax), output, size=(10.0, 3.5))
    print(f"wrote {output}")
    return 0


def default_plot_path(file: Path, kind: str) -> Path:
    """Where ``road plot FILE`` writes without ``-o``: ``<stem>_<kind>.png`` beside FILE."""
    return Path(file).with_name(f"{Path(file).stem}_{kind}.png")
