"""The :class:`RoadProfile` result and its NPZ / CSV files."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.arrays import readonly
from truckroad_sim.config import ConfigError, from_dict, to_dict
from truckroad_sim.io import atomic_write_bytes
from truckroad_sim.road.spec import RoadSpec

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
        if not (np.all(np.isfinite(left)) and np.all(np.isfinite(right))):
            raise ValueError("road heights contain NaN or inf")
        zeros = np.zeros_like(left)
        el = zeros if self.event_left is None else np.asarray(self.event_left, float)
        er = zeros if self.event_right is None else np.asarray(self.event_right, float)
        if el.shape != left.shape or er.shape != left.shape:
            raise ValueError("event layers must have the shape of the heights")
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

    @property
    def has_events(self) -> bool:
        """Whether an event layer is present."""
        return bool(np.any(self.event_left) or np.any(self.event_right))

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

    def _header(self) -> dict[str, Any]:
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
                header=np.array(json.dumps(self._header())),
            )
            atomic_write_bytes(p, buf.getvalue())
        elif suffix == ".csv":
            buf = io.StringIO()
            buf.write("# " + json.dumps(self._header()) + "\n")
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
            from truckroad_sim.road.crg import write_crg

            write_crg(self, p)
        else:
            raise ValueError(f"{p}: unknown road file type {suffix!r}; use .npz, .csv or .crg")
        return p


def _from_header(header: dict[str, Any], source: str, arrays: dict[str, NDArray]) -> RoadProfile:
    if header.get("format") != _FORMAT:
        raise ConfigError(
            f"{source}: not a truckroad_sim road profile (format {header.get('format')!r})"
        )
    spec = None
    if header.get("spec") is not None:
        spec = from_dict(RoadSpec, header["spec"], source=source, where="spec")
    seed = header.get("seed")
    meta = dict(header.get("meta") or {})
    meta.setdefault("source_file", source)
    return RoadProfile(
        float(header["dx"]),
        arrays["left"],
        arrays["right"],
        arrays["event_left"],
        arrays["event_right"],
        spec,
        None if seed is None else int(seed),
        float(header.get("x0", 0.0)),
        meta,
    )


def load_profile(path: str | Path) -> RoadProfile:
    """Read a profile written by :meth:`RoadProfile.save` (``.npz``, ``.csv``) or any ``.crg``.

    Raises
    ------
    FileNotFoundError, ConfigError, ValueError
        With the file name and what is wrong.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such road file")
    suffix = p.suffix.lower()
    if suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in ("left", "right", "event_left", "event_right")}
        return _from_header(header, str(p), arrays)
    if suffix == ".csv":
        with p.open() as fh:
            first = fh.readline()
        if not first.startswith("# {"):
            raise ConfigError(f"{p}: missing the '# {{...}}' header line of a truckroad_sim CSV")
        header = json.loads(first[2:])
        data = np.loadtxt(p, delimiter=",", skiprows=2, ndmin=2)
        arrays = dict(
            zip(("left", "right", "event_left", "event_right"), data[:, 1:5].T, strict=True)
        )
        return _from_header(header, str(p), arrays)
    if suffix == ".crg":
        from truckroad_sim.road.crg import read_crg

        return read_crg(p)
    raise ValueError(f"{p}: unknown road file type {suffix!r}; use .npz, .csv or .crg")
