"""``truckroad estimate FILE``: road class, Gd(n0), RMS and the Method 2 index of a record."""

from __future__ import annotations

import argparse
from pathlib import Path

from truckroad_sim.cli import warn
from truckroad_sim.cli.can import source_address

__all__ = ["load_signal", "register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``estimate`` command."""
    p = sub.add_parser(
        "estimate",
        help="estimate the road class from a level signal (a Drive, a CAN log, a CSV/NPZ)",
        description="Method 1 (road PSD through the inverse quarter-car: ISO class, Gd(n0), "
        "RMS class) and Method 2 (band-pass RMS index) of Lundström 2009. FILE is a Drive "
        ".npz (t, speed, level), a J1939 CAN log (.blf, .asc, .trc, .log, python-can .csv: "
        "ASC3 level, CCVS1 speed, VW axle weight, decoded with the shipped DBC), or a "
        ".npz/.csv with a time column (time or t [s]), speed [m/s] and a level column [m].",
    )
    p.add_argument("file", type=Path, help="Drive .npz, CAN log, or .npz/.csv series")
    p.add_argument("--level", help="name of the level channel (default: level_rl, level, ...)")
    p.add_argument(
        "--source",
        action="append",
        type=source_address,
        metavar="MESSAGE=ADDRESS",
        help="CAN logs: decode MESSAGE from this source address instead of its DBC sender's, "
        "e.g. ASC3=0x30 (repeat for CCVS1=0x17 ...)",
    )
    p.add_argument("--axle-load", type=float, help="axle load [kg] for the model (Ms = load/2)")
    p.add_argument("--ecu-cutoff", type=float, help="declared low-pass of the signal chain [Hz]")
    p.add_argument("--resolution", type=float, help="declared quantisation step [m]")
    p.add_argument(
        "--bands",
        choices=("thesis", "iso"),
        default="thesis",
        help="thesis: third-octaves over 0.02-1/(2 pi) cycles/m (default); iso: octaves "
        "over 2^-6.5-2^1.5",
    )
    p.add_argument("--smooth", action="store_true", help="Kalman + RTS smoothing first (5.4)")
    p.add_argument("--along", type=float, metavar="STEP", help="also estimate every STEP m")
    p.add_argument("--window", type=float, default=500.0, help="window of --along [m] (500)")
    p.add_argument("--json", type=Path, help="write the result as JSON")
    p.add_argument("--plot", type=Path, help="write the estimated road PSD plot")
    p.add_argument("--sensitivity-plot", type=Path, help="write the sensitivity plot (fig. 6.1)")
    p.set_defaults(func=_estimate)


def load_signal(
    path: Path,
    level: str | None = None,
    axle_load: float | None = None,
    ecu_cutoff: float | None = None,
    resolution: float | None = None,
    sources: dict[str, int] | None = None,
):
    """Read a record into a :class:`~truckroad_sim.estimator.LevelSignal`.

    ``sources`` (CAN logs only) maps DBC message names to the source address to decode
    them from instead of the DBC sender's (``{"ASC3": 0x30}``); see
    :func:`~truckroad_sim.can.decode`.
    """

    import numpy as np

    from truckroad_sim.constants import GRAVITY
    from truckroad_sim.estimator import LevelSignal
    from truckroad_sim.io import FileFormatError, npz_json, read_npz

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if _is_can_log(path):
        return _signal_from_can_log(path, axle_load, ecu_cutoff, resolution, sources)
    if path.suffix == ".npz":
        names = _npz_names(path)
        data = read_npz(path, (), names, what="Drive or series file")
        meta = npz_json(data, "meta", path) if "meta" in data else {}
        data.pop("meta", None)
    elif path.suffix == ".csv":
        import warnings

        delimiter = _csv_delimiter(path)
        try:
            with warnings.catch_warnings():
                # numpy warns (and then fails on) empty or ragged files: we say why instead
                warnings.simplefilter("ignore")
                arr = np.genfromtxt(path, delimiter=delimiter, names=True, encoding="utf-8")
        except (ValueError, UnicodeDecodeError, IndexError, TypeError) as exc:
            hint = "; numbers must use '.' as the decimal separator" if delimiter == ";" else ""
            raise FileFormatError(f"{path}: not a CSV table of series: {exc}{hint}") from None
        if (
            delimiter == ";"
            and arr.dtype.names
            and any(np.isnan(np.asarray(arr[k], float)).all() for k in arr.dtype.names)
        ):
            raise FileFormatError(
                f"{path}: a column of this ';'-separated table holds no number: numbers must "
                "use '.' as the decimal separator (decimal commas are not read)"
            )
        if arr.dtype.names is None:
            raise FileFormatError(f"{path}: no header row of column names (time, speed, level)")
        data = {k: np.atleast_1d(np.asarray(arr[k], float)) for k in arr.dtype.names}
        meta = {}
    else:
        raise ValueError(f"{path}: use a .npz (Drive or log) or a .csv file")
    if axle_load is None and "tyre_force" in data and np.ndim(data["tyre_force"]) == 2:
        # a Drive: the rear axle load is the mean rear tyre force over g
        axle_load = float(np.mean(np.sum(data["tyre_force"][:, 2:], axis=1)) / GRAVITY)
    data = {k: v for k, v in data.items() if np.ndim(v) == 1}
    _check_lengths(path, data, level)
    if axle_load is None and isinstance(meta, dict) and meta.get("axle_load"):
        axle_load = float(meta["axle_load"])
    try:
        return LevelSignal.from_drive(
            data, level=level, axle_load=axle_load, ecu_cutoff=ecu_cutoff, resolution=resolution
        )
    except (ValueError, TypeError) as exc:
        raise FileFormatError(f"{path}: {exc}") from None


def _npz_names(path: Path) -> tuple[str, ...]:
    """Array names in an ``.npz`` (from its zip directory; nothing is decompressed)."""
    import zipfile

    from truckroad_sim.io import FileFormatError

    try:
        with zipfile.ZipFile(path) as zf:
            return tuple(n[:-4] if n.endswith(".npy") else n for n in zf.namelist())
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise FileFormatError(
            f"{path}: not a readable .npz: {exc}; the file is truncated, corrupt or of another type"
        ) from None


def _check_lengths(path: Path, data: dict, level: str | None) -> None:
    """The time axis, the speed and the level must have one sample each per instant."""
    from truckroad_sim.estimator.signals import LEVEL_NAMES, TIME_NAMES
    from truckroad_sim.io import FileFormatError

    t_name = next((n for n in TIME_NAMES if n in data), None)
    if t_name is None:
        return  # from_drive names what is missing
    lvl = level or next((n for n in LEVEL_NAMES if n in data), None)
    n = data[t_name].size
    bad = [f"{k} has {data[k].size}" for k in ("speed", lvl) if k in data and data[k].size != n]
    if bad:
        raise FileFormatError(
            f"{path}: the time axis {t_name!r} has {n} samples but "
            + ", ".join(bad)
            + "; every series needs one value per time sample"
        )
    if n < 8:
        raise FileFormatError(f"{path}: {n} time samples; an estimate needs at least 8")


_CAN_SUFFIXES = (".blf", ".asc", ".trc", ".log", ".mf4")


def _is_can_log(path: Path) -> bool:
    if path.suffix.lower() in _CAN_SUFFIXES:
        return True
    if path.suffix.lower() == ".csv":  # python-can's CSV log, not a table of series
        with path.open(encoding="utf-8", errors="replace") as fh:
            return fh.readline().startswith("timestamp,arbitration_id")
    return False


#: Longest stretch [s] without a valid level (or speed) sample that linear interpolation
#: bridges. A few lost or not-available frames are normal on a bus; beyond half a second
#: (10 m at 20 m/s, a wavelength inside Method 1's bands) an interpolated line would stand
#: in for road that was never measured, so the log is cut there instead.
MAX_GAP_S = 0.5
_LEVEL = "ASC3.RelativeLevelRearAxleLeft"
_SPEED = "CCVS1.WheelBasedVehicleSpeed"


def _signal_from_can_log(path, axle_load, ecu_cutoff, resolution, sources=None):
    """A J1939 log decoded with the shipped DBC: ASC3 rear-left level, CCVS1 speed and
    (when on the bus) the VW axle weight.

    The level frames are put on their own broadcast schedule (period fitted to the time
    stamps, each frame in its slot), so the estimator sees the samples the ECU sent, not a
    linear interpolation between them at a rate a little off theirs (that low-passes the
    signal by up to a third of its power at a quarter of the rate). Lost frames are
    filled in by index; a stretch of more than :data:`MAX_GAP_S` without level or speed
    cuts the log, and the longest stretch without one is estimated, with a warning.
    """

    import numpy as np

    from truckroad_sim.can import decode, read_log
    from truckroad_sim.estimator import LevelSignal
    from truckroad_sim.io import FileFormatError

    def read():
        frames = read_log(path)
        return frames, decode(frames, sources=dict(sources or {}))

    try:
        frames, log = _quietly(path, read)
    except ValueError as exc:
        msg = str(exc)
        raise FileFormatError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None
    for key in (_LEVEL, _SPEED):
        if key not in log.signals:
            raise FileFormatError(_missing(path, key, frames, log))
    t_level, level = log.series(_LEVEL)
    t_speed, speed = log.series(_SPEED)
    for key, t, what in ((_LEVEL, t_level, "level"), (_SPEED, t_speed, "speed")):
        if t.size < 8:
            sig = log[key]
            raise FileFormatError(
                f"{path}: {t.size} valid {key} frames of {sig.t.size} (the rest not available "
                f"or error); an estimate needs at least 8 {what} samples"
            )
    notes: list[str] = []
    lo, hi = _longest_stretch(path, log, t_level, t_speed, notes)
    inside = (t_level >= lo) & (t_level <= hi)
    t_level, level = t_level[inside], level[inside]
    if t_level.size < 8:
        raise FileFormatError(
            f"{path}: the longest stretch without a gap of more than {MAX_GAP_S:g} s in "
            f"{_LEVEL} or {_SPEED} holds {t_level.size} level samples; an estimate needs 8"
        )
    t_grid, y, fs = _on_schedule(path, t_level, level, notes)
    if axle_load is None and "VW.AxleWeight" in log.signals:
        _, w = log.series("VW.AxleWeight")
        axle_load = float(np.mean(w)) if w.size else None
    for note in notes:
        warn(f"{path}: {note}")
    return LevelSignal(
        y,
        fs,
        np.interp(t_grid, t_speed, speed),
        axle_load=axle_load,
        ecu_cutoff=ecu_cutoff,
        resolution=resolution,
        source=f"{path} ({_LEVEL})",
    )


def _missing(path: Path, key: str, frames, log) -> str:
    """Why ``key`` is not in the decoded log, and how to get it."""
    import numpy as np

    from truckroad_sim.can import load_database, pgn_of

    message = key.split(".")[0]
    msg = load_database().get_message_by_name(message)
    pgn, sender = pgn_of(msg.frame_id), msg.frame_id & 0xFF
    other = {k: n for k, n in log.excluded.items() if k.startswith(f"{message} from source ")}
    if other:
        seen = ", ".join(f"{k.rsplit(' ', 1)[1]} ({n} frames)" for k, n in other.items())
        best = max(other, key=other.__getitem__).rsplit(" ", 1)[1]
        return (
            f"{path}: no {message} (PGN {pgn}) from source {sender:#04x}, the DBC's sender; "
            f"{message} came from {seen}: pick one with --source {message}={best}"
        )
    channels = [k for k in log.excluded if k.startswith("channel ")]
    if channels and np.any(pgn_of(frames.can_id) == pgn):
        return (
            f"{path}: no {message} (PGN {pgn}) on channel {log.meta.get('channel')}, the "
            f"channel with the most DBC frames; the log also has {', '.join(channels)}: "
            f"decode another with 'truckroad can decode {path} --channel N' to see what it holds"
        )
    found = sorted(log.signals)
    names = sorted({k.split(".")[0] for k in found})
    unknown = sorted(log.unknown_ids.items(), key=lambda kv: -kv[1])[:5]
    what = ", ".join(names) if names else "no DBC message"
    if unknown:
        what += "; most frequent other identifiers: " + ", ".join(
            f"{cid:#010x} (PGN {pgn_of(cid)}, {n} frames)" for cid, n in unknown
        )
    return (
        f"{path}: no {message} (PGN {pgn}) frames; the log holds {what}. The estimate needs "
        f"{_LEVEL} and {_SPEED} (see 'truckroad can decode {path}')"
    )


def _csv_delimiter(path: Path) -> str:
    """The separator of a series table: ',' (python-can, numpy), or ';' / tab as other
    tools export, told by the header line."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            header = f.readline()
    except OSError:
        return ","
    if "," not in header:
        for d in (";", "\t"):
            if d in header:
                return d
    return ","


def _longest_stretch(path, log, t_level, t_speed, notes):
    """Start and end [s] of the longest time span where level and speed both have valid
    samples no more than :data:`MAX_GAP_S` (plus their own period) apart."""
    from truckroad_sim.estimator.sampling import longest_common_stretch
    from truckroad_sim.io import FileFormatError

    keys = (_LEVEL, _SPEED)
    try:
        a, b, found = longest_common_stretch((t_level, t_speed), MAX_GAP_S)
    except ValueError:
        raise FileFormatError(
            f"{path}: {_LEVEL} (t = {t_level[0]:.1f}-{t_level[-1]:.1f} s) and {_SPEED} "
            f"(t = {t_speed[0]:.1f}-{t_speed[-1]:.1f} s) do not overlap in time"
        ) from None
    if not found:
        return a, b
    lo, hi = max(t_level[0], t_speed[0]), min(t_level[-1], t_speed[-1])
    described = []
    for i, ga, gb in sorted(found, key=lambda g: (g[1], g[2])):
        frames = log[keys[i]].t
        na = int(((frames > ga) & (frames < gb)).sum())
        why = f"{na} frames not available or error" if na else "no frames"
        described.append(f"{gb - ga:.1f} s of {keys[i].split('.')[0]} from t = {ga:.1f} s ({why})")
    notes.append(
        f"{len(found)} gap(s) of more than {MAX_GAP_S:g} s without a valid sample ("
        + "; ".join(described[:5])
        + (", ..." if len(found) > 5 else "")
        + f"): estimated on the longest stretch without one, t = {a:.1f}-{b:.1f} s "
        f"({b - a:.1f} of {hi - lo:.1f} s); cut the log to estimate another"
    )
    return a, b


def _on_schedule(path, t, y, notes):
    """The level samples on the ECU's schedule: ``(grid times [s], level [m], rate [Hz])``
    (:func:`truckroad_sim.estimator.sampling.on_schedule`), with notes on what it did."""
    import numpy as np

    from truckroad_sim.estimator.sampling import on_schedule
    from truckroad_sim.io import FileFormatError

    try:
        s = on_schedule(t, y)
    except ValueError as exc:
        raise FileFormatError(
            f"{path}: {_LEVEL} frames: {exc}; the log's time stamps are broken"
        ) from None
    if not s.regular:
        dt = np.diff(t)
        notes.append(
            f"the {_LEVEL} frames do not follow a fixed period (median interval "
            f"{1e3 / s.fs:.1f} ms, intervals {1e3 * dt.min():.1f}-{1e3 * dt.max():.1f} ms); "
            f"resampled by linear interpolation at {s.fs:.4g} Hz, which attenuates the level "
            "near half that rate"
        )
    elif s.missing:
        notes.append(
            f"{s.missing} of {s.t.size} {_LEVEL} samples missing or not available (up to "
            f"{s.longest_missing} in a row), filled by linear interpolation"
        )
    return s.t, s.values, s.fs


def _quietly(path: Path, read):
    """``read()``, with each CanLogWarning printed as one line "truckroad: warning: <file>:
    <message>"
    instead of Python's two-line warning with the source line of the library."""
    import warnings

    from truckroad_sim.can import CanLogWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = read()
    for w in caught:
        if not issubclass(w.category, CanLogWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            continue
        msg = " ".join(str(w.message).split())
        msg = msg.removeprefix(f"{path}: ").removeprefix(f"{path.name}: ")
        warn(f"{path}: {msg}")
    return out


def _truth(path: Path):
    """Classification of the road the rear-left wheel drove over, when it is known.

    A simulated Drive carries the road under each wheel; a simulated CAN log carries it in
    its ground-truth sidecar (``<log>.truth.npz``). The road height under the rear-left
    wheel is resampled onto distance (``x`` of the front axle) and classified.
    """
    import numpy as np

    from truckroad_sim.io import read_npz
    from truckroad_sim.road import classify

    arrays = None
    if path.suffix == ".npz":
        z = read_npz(path, (), ("road", "x"), what="Drive")
        if {"road", "x"} <= set(z):
            arrays = z
    else:
        from truckroad_sim.can.truth import truth_path

        side = truth_path(path)
        if side.is_file():
            z = read_npz(side, (), ("drive.road", "drive.x"), what="ground-truth sidecar")
            if {"drive.road", "drive.x"} <= set(z):
                arrays = {"road": z["drive.road"], "x": z["drive.x"]}
    if arrays is None or np.ndim(arrays["road"]) != 2 or np.shape(arrays["road"])[1] != 4:
        return None
    x, h = arrays["x"], arrays["road"][:, 2]
    dx = 0.05
    grid = np.arange(x[0], x[-1], dx)
    if grid.size < 64:
        return None
    return classify(np.interp(grid, x, h), dx=dx)


def _estimate(args: argparse.Namespace) -> int:
    from truckroad_sim.estimator import Method1Config, estimate, estimate_along
    from truckroad_sim.io import FileFormatError, atomic_write_json, check_output_file

    for option in ("json", "plot", "sensitivity_plot"):
        if getattr(args, option) is not None:  # before any work
            check_output_file(getattr(args, option), "--" + option.replace("_", "-"))
    try:
        sig = load_signal(
            args.file,
            args.level,
            args.axle_load,
            args.ecu_cutoff,
            args.resolution,
            dict(args.source or ()),
        )
    except FileFormatError as exc:  # the library's hint names its keyword, not the option
        raise FileFormatError(
            str(exc).replace("pass level='attribute name'", "pass --level NAME (a 1-D series)")
        ) from None
    cfg = Method1Config.iso() if args.bands == "iso" else Method1Config.thesis()
    res = estimate(sig, config=cfg, smooth=args.smooth)
    print(f"{args.file}: {sig.length:.0f} m, {sig.duration:.1f} s at {sig.fs:g} Hz")
    print(res.summary())
    out = {
        "file": str(args.file),
        "method1": None if res.method1 is None else res.method1.to_dict(),
        "method1_error": res.method1_error,
        "method2_rms_m": res.method2.rms,
        "method2_band_hz": list(res.method2.band),
        "method2_warnings": list(res.method2.warnings),
        "smoothed": res.smoothed,
    }
    if args.along:
        along = estimate_along(sig, args.along, args.window, config=cfg)
        print(f"every {args.along:g} m over {args.window:g} m windows:")
        for a, b, c, g, i in zip(
            along.start, along.stop, along.iso_class, along.gd_n0, along.index, strict=True
        ):
            print(
                f"  {a:8.0f}-{b:8.0f} m  class {c or '-'}  Gd(n0) {g * 1e6:9.1f}e-6 m^3  "
                f"index {i * 1e3:.3f} mm"
            )
        out["along"] = {
            "start_m": along.start.tolist(),
            "stop_m": along.stop.tolist(),
            "iso_class": list(along.iso_class),
            "gd_n0_m3": [None if g != g else float(g) for g in along.gd_n0],
            "valid": along.valid.tolist(),
            "method2_rms_m": along.index.tolist(),
        }
    if args.json:
        atomic_write_json(args.json, out)
        print(f"wrote {args.json}")
    if args.plot and res.method1 is not None:
        from truckroad_sim.estimator.plot import plot_estimate
        from truckroad_sim.figures import save_figure

        truth = _truth(args.file)
        save_figure(
            lambda ax: plot_estimate(res.method1, truth, ax=ax, title=args.file.name), args.plot
        )
        print(f"wrote {args.plot}" + (" (with the true road PSD)" if truth else ""))
    if args.sensitivity_plot:
        from truckroad_sim.estimator import model_for, sensitivity
        from truckroad_sim.estimator.plot import plot_sensitivity
        from truckroad_sim.figures import save_figure

        model = model_for(sig, None)
        save_figure(lambda ax: plot_sensitivity(sensitivity(model), ax), args.sensitivity_plot)
        print(f"wrote {args.sensitivity_plot}")
    return 0
