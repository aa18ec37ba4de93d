"""The :class:`RoadProfile` result and its NPZ / CSV files."""

from __future__ import annotations

import io
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.arrays import readonly
from truckroad_sim.config import from_dict, to_dict
from truckroad_sim.io import FileFormatError, atomic_write_bytes, npz_json, read_npz
from truckroad_sim.limits import MEMORY_ENV, format_bytes, max_memory_bytes
from truckroad_sim.road.crg import read_crg_tracks, write_crg
from truckroad_sim.road.spec import RoadSpec, event_layer

__all__ = ["RoadProfile", "load_profile"]

_FORMAT = "truckroad_sim.RoadProfile/1"


@dataclass(frozen=True, eq=False)
class RoadProfile:
    """Heights of the left and right wheel tracks of a road.

    Attributes
    ----------
    dx : float
        Sampling interval [m].
    left, right : ndarray, shape (N,)
        Road heights [m] at ``x = x0 + i dx`` (base road plus event layer): what the
        tyres drive over.
    event_left, event_right : ndarray, shape (N,)
        The localised-event layer [m] included in ``left``/``right`` (zeros when there
        are no events); :attr:`base_left` / :attr:`base_right` are the stationary road
        whose class is known.
    spec : RoadSpec or None
        The specification that generated the profile (None for an imported one).
    seed : int or None
        The seed the generator was started from (None if a Generator without a
        recoverable seed was passed, or for an imported profile).
    x0 : float
        Position of the first sample [m].
    meta : dict
        Provenance (package versions, creation time, source file).
    """

    dx: float
    left: NDArray[np.float64]
    right: NDArray[np.float64]
    event_left: NDArray[np.float64] | None = None
    event_right: NDArray[np.float64] | None = None
    spec: RoadSpec | None = None
    seed: int | None = None
    x0: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        left, right = np.asarray(self.left, float), np.asarray(self.right, float)
        if left.ndim != 1 or left.shape != right.shape or left.size < 2:
            raise ValueError(
                f"left and right must be 1-D arrays of equal length >= 2, got shapes "
                f"{left.shape} and {right.shape}"
            )
        if not (self.dx > 0 and np.isfinite(self.dx)):
            raise ValueError(f"dx must be positive metres, got {self.dx!r}")
        if not math.isfinite(self.x0):
            raise ValueError(f"x0 must be a finite position in metres, got {self.x0!r}")
        zeros = np.zeros_like(left)
        el = zeros if self.event_left is None else np.asarray(self.event_left, float)
        er = zeros if self.event_right is None else np.asarray(self.event_right, float)
        if el.shape != left.shape or er.shape != left.shape:
            raise ValueError("event layers must have the shape of the heights")
        for name, a in (("left", left), ("right", right), ("event_left", el), ("event_right", er)):
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(
                    f"{name} heights contain {int(bad.sum())} NaN or inf value(s), first at "
                    f"sample {i} (x = {self.x0 + i * self.dx:g} m); fill or cut them"
                )
        object.__setattr__(self, "left", readonly(left))
        object.__setattr__(self, "right", readonly(right))
        object.__setattr__(self, "event_left", readonly(el))
        object.__setattr__(self, "event_right", readonly(er))
        object.__setattr__(self, "dx", float(self.dx))
        object.__setattr__(self, "x0", float(self.x0))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.left.size)

    @property
    def length(self) -> float:
        """Length covered, ``n * dx`` [m]."""
        return self.n * self.dx

    @property
    def x(self) -> NDArray[np.float64]:
        """Positions of the samples [m]."""
        return self.x0 + self.dx * np.arange(self.n)

    @property
    def base_left(self) -> NDArray[np.float64]:
        """Left track without the event layer [m]."""
        return self.left - self.event_left

    @property
    def base_right(self) -> NDArray[np.float64]:
        """Right track without the event layer [m]."""
        return self.right - self.event_right

    def track(self, side: str, base: bool = False) -> NDArray[np.float64]:
        """Heights of ``side`` ('left' or 'right') [m], optionally without events."""
        if side not in ("left", "right"):
            raise ValueError(f"track side {side!r}: use 'left' or 'right'")
        if base:
            return self.base_left if side == "left" else self.base_right
        return self.left if side == "left" else self.right

    def slice(self, start: float, stop: float) -> RoadProfile:
        """The part between ``start`` and ``stop`` [m] (sample-aligned), same spec and seed."""
        i0 = max(0, round((start - self.x0) / self.dx))
        i1 = min(self.n, round((stop - self.x0) / self.dx))
        if i1 - i0 < 2:
            raise ValueError(f"slice {start:g}..{stop:g} m holds fewer than 2 samples")
        return RoadProfile(
            self.dx,
            self.left[i0:i1],
            self.right[i0:i1],
            self.event_left[i0:i1],
            self.event_right[i0:i1],
            self.spec,
            self.seed,
            self.x0 + i0 * self.dx,
            dict(self.meta),
        )

    # ----------------------------------------------------------------- files

    def header(self) -> dict[str, Any]:
        """The JSON header stored in every file: format tag, dx, x0, seed, spec, meta."""
        return {
            "format": _FORMAT,
            "dx": self.dx,
            "x0": self.x0,
            "seed": None if self.seed is None else str(self.seed),
            "spec": None if self.spec is None else to_dict(self.spec),
            "meta": self.meta,
        }

    def save(self, path: str | Path) -> Path:
        """Write the profile to ``.npz``, ``.csv`` or ``.crg`` (by suffix), atomically.

        NPZ and CSV round-trip bit-exactly (CSV with 17 significant digits) and keep
        the spec, seed and provenance; CRG is OpenCRG (see :mod:`truckroad_sim.road.crg`).
        """
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix == ".npz":
            buf = io.BytesIO()
            np.savez_compressed(
                buf,
                left=self.left,
                right=self.right,
                event_left=self.event_left,
                event_right=self.event_right,
                header=np.array(json.dumps(self.header())),
            )
            atomic_write_bytes(p, buf.getvalue())
        elif suffix == ".csv":
            buf = io.StringIO()
            buf.write("# " + json.dumps(self.header()) + "\n")
            cols = np.column_stack(
                [self.x, self.left, self.right, self.event_left, self.event_right]
            )
            np.savetxt(
                buf,
                cols,
                fmt="%.17g",
                delimiter=",",
                header="x_m,left_m,right_m,event_left_m,event_right_m",
                comments="",
            )
            atomic_write_bytes(p, buf.getvalue().encode())
        elif suffix == ".crg":
            write_crg(self, p)
        else:
            raise ValueError(f"{p}: unknown road file type {suffix!r}; use .npz, .csv or .crg")
        return p


_ARRAYS = ("left", "right", "event_left", "event_right")
#: A header's dx may differ from its spec's by rounding only (the spec is the source).
_DX_RTOL = 1e-9


def _from_header(header: Any, source: str, arrays: dict[str, NDArray]) -> RoadProfile:
    """A RoadProfile from a file's header and arrays, checked against each other."""
    if not isinstance(header, dict) or header.get("format") != _FORMAT:
        got = header.get("format") if isinstance(header, dict) else header
        raise FileFormatError(f"{source}: not a truckroad_sim road profile (format {got!r})")
    spec = None
    if header.get("spec") is not None:
        spec = from_dict(RoadSpec, header["spec"], source=source, where="spec")
    seed, meta, x0 = header.get("seed"), header.get("meta") or {}, header.get("x0", 0.0)
    dx = header.get("dx")
    for key, value, ok in (
        ("dx", dx, isinstance(dx, int | float) and not isinstance(dx, bool)),
        ("x0", x0, isinstance(x0, int | float) and not isinstance(x0, bool)),
        ("seed", seed, seed is None or (isinstance(seed, str) and seed.isdigit())),
        ("meta", meta, isinstance(meta, dict)),
    ):
        if not ok:
            raise FileFormatError(f"{source}: header key {key!r}: bad value {value!r}")
    if spec is not None and abs(float(dx) - spec.dx) > _DX_RTOL * spec.dx:
        raise FileFormatError(
            f"{source}: header key 'dx': {dx!r} m, but the spec that generated the road has "
            f"dx = {spec.dx!r} m; the file is inconsistent (edited or damaged)"
        )
    meta = dict(meta)
    meta.setdefault("source_file", source)
    try:
        return RoadProfile(
            float(dx),
            arrays["left"],
            arrays["right"],
            arrays["event_left"],
            arrays["event_right"],
            spec,
            None if seed is None else int(seed),
            float(x0),
            meta,
        )
    except (ValueError, TypeError) as exc:
        raise FileFormatError(f"{source}: {exc}") from None


def _read_csv(p: Path) -> tuple[Any, dict[str, NDArray]]:
    try:
        with p.open(encoding="utf-8") as fh:
            first = fh.readline()
            if not first.startswith("# {"):
                raise FileFormatError(
                    f"{p}: missing the '# {{...}}' header line of a truckroad_sim CSV; road "
                    "CSVs are written by RoadProfile.save (for plain heights, build "
                    "RoadProfile(dx, left, right) and save it)"
                )
            header = json.loads(first[2:])
            fh.readline()  # column names
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "no data": reported below
                data = np.loadtxt(fh, delimiter=",", ndmin=2)
    except FileFormatError:
        raise
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except (ValueError, RecursionError) as exc:
        raise FileFormatError(f"{p}: not a truckroad_sim road CSV: {exc}") from None
    if data.size == 0:
        raise FileFormatError(f"{p}: the road CSV has a header but no data rows")
    if data.shape[1] != 5:
        raise FileFormatError(
            f"{p}: a road CSV has 5 columns (x, left, right, event_left, event_right), "
            f"found {data.shape[1]}"
        )
    if isinstance(header, dict) and isinstance(header.get("dx"), int | float):
        # The x column must be the grid the header declares (x0 + i dx).
        x0 = header.get("x0", 0.0) if isinstance(header.get("x0"), int | float) else 0.0
        grid = x0 + header["dx"] * np.arange(data.shape[0])
        err = np.max(np.abs(data[:, 0] - grid)) if data.size else 0.0
        if not err <= 1e-6 * max(1.0, float(np.max(np.abs(grid)))):
            raise FileFormatError(
                f"{p}: column x_m is not the header's grid x0 + i dx (dx = {header['dx']!r} m, "
                f"x0 = {x0!r} m; off by up to {err:.3g} m)"
            )
    return header, dict(zip(_ARRAYS, data[:, 1:5].T, strict=True))


def _read_crg(p: Path, track_width: float | None) -> RoadProfile:
    tracks = read_crg_tracks(p, track_width)
    if tracks.header is None:
        try:
            return RoadProfile(
                tracks.dx,
                tracks.left,
                tracks.right,
                x0=tracks.x0,
                meta={"source_file": str(p), "format": "OpenCRG"}
                | ({"crg_nan_filled": tracks.filled} if tracks.filled else {}),
            )
        except ValueError as exc:
            raise FileFormatError(f"{p}: {exc}") from None
    # The CRG surface holds base + events; the event layer itself is not in the file,
    # so it is rebuilt from the spec when there is one.
    n = tracks.left.size
    header = tracks.header
    events = np.zeros((2, n))
    if header.get("spec") is not None:
        spec = from_dict(RoadSpec, header["spec"], source=str(p), where="spec")
        events = event_layer(spec.events, n, tracks.dx, tracks.x0)
    arrays = {
        "left": tracks.left,
        "right": tracks.right,
        "event_left": events[0],
        "event_right": events[1],
    }
    dx = header.get("dx")
    if isinstance(dx, int | float) and abs(tracks.dx - dx) > 1e-6 * abs(dx):
        raise FileFormatError(
            f"{p}: the file's u_inc {tracks.dx!r} m differs from its truckroad_sim header's "
            f"dx {dx!r} m; the file is inconsistent (edited or damaged)"
        )
    return _from_header(header, str(p), arrays)


def load_profile(path: str | Path, track_width: float | None = None) -> RoadProfile:
    """Read a profile written by :meth:`RoadProfile.save` (``.npz``, ``.csv``) or any ``.crg``.

    Parameters
    ----------
    path : str or Path
        The file; the type follows the suffix.
    track_width : float, optional
        For OpenCRG files not written by this package: the tracks are sampled at
        ``v = -/+ track_width/2`` [m] (default 1.82 m).

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ConfigError
        (:class:`~truckroad_sim.io.FileFormatError`) with the file name and what is wrong:
        truncated or corrupt file, missing array or header key, a header inconsistent
        with its spec, a spec that does not validate.
    ValueError
        For an unknown suffix.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such road file")
    suffix = p.suffix.lower()
    if suffix in (".csv", ".crg"):
        # Text and CRG parsers hold the file and its arrays at once: about 3x its size.
        need, limit = 3 * p.stat().st_size, max_memory_bytes()
        if need > limit:
            raise FileFormatError(
                f"{p}: reading it takes about {format_bytes(need)} of memory, more than the "
                f"limit of {format_bytes(limit)} ({MEMORY_ENV}); refused before reading"
            )
    if suffix == ".npz":
        arrays = read_npz(p, ("header", *_ARRAYS), what="road profile")
        header = npz_json(arrays, "header", p)
        return _from_header(header, str(p), arrays)
    if suffix == ".csv":
        header, arrays = _read_csv(p)
        return _from_header(header, str(p), arrays)
    if suffix == ".crg":
        return _read_crg(p, track_width)
    raise ValueError(f"{p}: unknown road file type {suffix!r}; use .npz, .csv or .crg")
