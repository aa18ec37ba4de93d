"""``truckroad estimate FILE``: road class, Gd(n0), RMS and the Method 2 index of a record."""

from __future__ import annotations

import argparse
from pathlib import Path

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
):
    """Read a record into a :class:`~truckroad_sim.estimator.LevelSignal`."""

    import numpy as np

    from truckroad_sim.constants import GRAVITY
    from truckroad_sim.estimator import LevelSignal
    from truckroad_sim.io import FileFormatError, npz_json, read_npz

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if _is_can_log(path):
        return _signal_from_can_log(path, axle_load, ecu_cutoff, resolution)
    if path.suffix == ".npz":
        names = _npz_names(path)
        data = read_npz(path, (), names, what="Drive or series file")
        meta = npz_json(data, "meta", path) if "meta" in data else {}
        data.pop("meta", None)
    elif path.suffix == ".csv":
        import warnings

        try:
            with warnings.catch_warnings():
                # numpy warns (and then fails on) empty or ragged files: we say why instead
                warnings.simplefilter("ignore")
                arr = np.genfromtxt(path, delimiter=",", names=True, encoding="utf-8")
        except (ValueError, UnicodeDecodeError, IndexError, TypeError) as exc:
            raise FileFormatError(f"{path}: not a CSV table of series: {exc}") from None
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


def _signal_from_can_log(path: Path, axle_load, ecu_cutoff, resolution):
    """A J1939 log decoded with the shipped DBC: ASC3 rear-left level, CCVS1 speed and
    (when on the bus) the VW axle weight, resampled onto the level's own rate."""
    import numpy as np

    from truckroad_sim.can import decode, read_log
    from truckroad_sim.estimator import LevelSignal

    log = _quietly(path, lambda: decode(read_log(path)))
    t_level, level = log.series("ASC3.RelativeLevelRearAxleLeft")
    if t_level.size < 8:
        raise ValueError(f"{path}: fewer than 8 valid ASC3 rear-left level frames")
    fs = 1.0 / float(np.median(np.diff(t_level)))
    if axle_load is None and "VW.AxleWeight" in log.signals:
        _, w = log.series("VW.AxleWeight")
        axle_load = float(np.mean(w)) if w.size else None
    return LevelSignal.from_mapping(
        {"level": (t_level, level), "speed": log.series("CCVS1.WheelBasedVehicleSpeed")},
        time=None,
        fs=round(fs, 6),
        axle_load=axle_load,
        ecu_cutoff=ecu_cutoff,
        resolution=resolution,
    )


def _quietly(path: Path, read):
    """``read()``, with each CanLogWarning printed as one line "warning: <file>: <message>"
    instead of Python's two-line warning with the source line of the library."""
    import sys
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
        print(f"warning: {path}: {msg}", file=sys.stderr)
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
    from truckroad_sim.io import FileFormatError, atomic_write_json

    try:
        sig = load_signal(args.file, args.level, args.axle_load, args.ecu_cutoff, args.resolution)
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
