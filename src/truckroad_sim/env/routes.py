"""Routes for the ride-height environment: road classes, speeds and payloads.

A route is a sequence of road segments, each with an ISO 8608 class and a target speed
coupled to it (rougher classes only at lower speeds), plus a payload. :class:`RouteSpec`
is the frozen, JSON-able description; :func:`realise` turns it into the arrays the
simulation reads (road heights on a grid, front-axle position at every control step).
Randomness comes only from the ``numpy.random.Generator`` passed in (the environment's
``np_random``) or, for the named frozen routes in :data:`FROZEN_ROUTES`, from fixed seeds.

numpy/scipy only: no MuJoCo, no Gymnasium.
"""

from __future__ import annotations

import json
import math
import numbers
import tomllib
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.road import RoadSpec, Segment, generate
from truckroad_sim.road.spec import Bump, Pothole

__all__ = [
    "CLASSES",
    "DEFAULT_CLASS_PROBS",
    "DEFAULT_CLASS_SPEEDS",
    "DOCK_RANGE",
    "FROZEN_ROUTES",
    "PAYLOADS",
    "Route",
    "RouteSpec",
    "check_draw_options",
    "episode_seed",
    "frozen_route",
    "load_routes",
    "realise",
    "route_set",
    "sample_route",
    "sample_route_v1",
    "save_routes",
]

#: Road classes the environment draws (index = class number used in ``info``).
CLASSES = ("A", "B", "C", "D", "E")
#: Payload presets of the environment: the two vehicle presets and a part load.
PAYLOADS = ("unladen", "part_load", "laden_40t")
#: Probability of each class per segment.
DEFAULT_CLASS_PROBS: dict[str, float] = {"A": 0.2, "B": 0.3, "C": 0.25, "D": 0.15, "E": 0.1}
#: Target speed range per class [km/h]: a class C road may still be driven at 85 km/h
#: (where lowering pays and hits the bump stops), D and E only slowly.
DEFAULT_CLASS_SPEEDS: dict[str, tuple[float, float]] = {
    "A": (72.0, 88.0),
    "B": (68.0, 88.0),
    "C": (55.0, 85.0),
    "D": (35.0, 55.0),
    "E": (15.0, 30.0),
}
#: Road sampling interval [m] (0.1 m carries wavelengths down to 0.2 m; the tyre
#: envelopes shorter ones anyway).
ROAD_DX = 0.1
#: Flat lead-in: the truck starts at rest-height on a level road [m].
LEAD_IN = 40.0
#: Accelerating / braking limits of the speed profile [m/s^2].
ACCEL, DECEL = 0.5, 1.0

#: v1 road types: (speed range [km/h], length range [m], weight). The speed is drawn
#: independently of the ISO class, so it does not give the roughness away: rough
#: motorway patches, smooth country roads and slow roadworks all occur.
ROAD_TYPES: dict[str, tuple[tuple[float, float], tuple[float, float], float]] = {
    "motorway": ((78.0, 88.0), (800.0, 2500.0), 0.3),
    "trunk": ((60.0, 80.0), (500.0, 1500.0), 0.25),
    "country": ((45.0, 70.0), (300.0, 1000.0), 0.2),
    "urban": ((25.0, 50.0), (200.0, 600.0), 0.15),
    "roadworks": ((30.0, 60.0), (200.0, 500.0), 0.1),
}
#: v1 class probabilities per class segment, the same at every speed.
V1_CLASS_PROBS: dict[str, float] = {"A": 0.15, "B": 0.3, "C": 0.3, "D": 0.25}
#: v1 class segment lengths [m].
V1_CLASS_LENGTH = (150.0, 900.0)
#: Localised events and their rate per km: pothole (one track, depth 20-50 mm),
#: expansion joint (both tracks, 15 mm gap and 8 mm step; on motorways and trunk
#: roads), speed bump (70 mm, 3.5 m; urban), railway crossing (two 20 mm rails 1.5 m
#: apart, both tracks).
EVENTS = ("pothole", "expansion_joint", "speed_bump", "railway_crossing")
_EVENT_RATE = {"pothole": 0.8, "expansion_joint": 0.5, "speed_bump": 1.5, "railway_crossing": 0.15}
_EVENT_TYPES = {
    "pothole": tuple(ROAD_TYPES),
    "expansion_joint": ("motorway", "trunk"),
    "speed_bump": ("urban",),
    "railway_crossing": ("trunk", "country", "urban", "roadworks"),
}
#: Speed the driver slows to around an event [m/s] (15 m either side).
EVENT_SPEED = {"speed_bump": 20.0 / 3.6, "railway_crossing": 40.0 / 3.6}
#: Stops per km on urban roads and roadworks, dwell range [s].
_STOP_RATE = {"urban": 1.5, "roadworks": 0.8}
_STOP_DWELL = (5.0, 40.0)
#: v1 destination dock (loading dock or trailer coupling) at the route end: the share of
#: docks at normal height, the range of the other dock heights relative to normal level
#: [m] and the dwell range [s]. The dock height is known in advance (the navigation's
#: destination, as a fleet's dispatch system gives it) and stays within the rear
#: suspension's travel (bump stop 75 mm below, rebound stop 100 mm above normal level).
DOCK_NORMAL_SHARE = 0.25
DOCK_RANGE = (-0.060, 0.080)
_DOCK_DWELL = (30.0, 90.0)
#: The dock stands this far before the route end [m] (the front axle's stop).
DOCK_BEFORE_END = 1.5
#: Rear suspension travel from normal level [m]: bump stop below, rebound stop above.
#: A dock height outside it cannot be reached.
DOCK_TRAVEL = (-0.075, 0.100)
#: Plausible target speeds [m/s]: the speed profile never goes below 1 m/s between
#: stops (a stop is a ``stops`` entry), and 40 m/s (144 km/h) is far above any truck's
#: limiter, so a larger value is almost certainly km/h given as m/s.
SPEED_RANGE = (1.0, 40.0)
#: Largest event size [m] accepted (depth, height or gap): beyond it the road event
#: leaves the range the tyre and suspension models are made for.
EVENT_SIZE_MAX = 0.15


def _road_events(pos: float, kind: str, size: float) -> tuple[Pothole | Bump, ...]:
    """Road-layer events of one route event (``size`` [m] is its main dimension)."""
    if kind == "pothole":
        return (Pothole(pos, 0.8, size, track="left", edge=0.05),)
    if kind == "expansion_joint":
        return (
            Pothole(pos, 0.12, size, track="both"),
            Bump(pos + 0.12, 0.6, 0.5 * size, track="both", profile="trapezoid", edge=0.05),
        )
    if kind == "speed_bump":
        return (Bump(pos, 3.5, size, track="both", profile="cosine"),)
    if kind == "railway_crossing":
        return tuple(
            Bump(pos + off, 0.15, size, track="both", profile="trapezoid", edge=0.03)
            for off in (0.0, 1.5)
        )
    raise ValueError(f"route event kind {kind!r}: use one of {', '.join(EVENTS)}")


@dataclass(frozen=True)
class RouteSpec:
    """A frozen route: everything needed to replay it bit for bit.

    Attributes
    ----------
    name : str
        Label (``"random"`` for a drawn route).
    segments : tuple of (float, str, float)
        ``(length [m], ISO class, target speed [m/s])`` in driving order.
    payload : str
        Vehicle preset: ``unladen``, ``part_load`` or ``laden_40t``.
    road_seed : int
        Seed of the road realisation.
    wobble : float
        Relative amplitude of the slow random speed variation [-].
    wobble_seed : int
        Seed of the speed variation.
    speeds : tuple of (float, float)
        v1: ``(length [m], target speed [m/s])`` drawn independently of the road class;
        empty (v0): each class segment's own speed.
    events : tuple of (float, str, float)
        v1: localised events ``(position [m], kind, size [m])``, kinds in :data:`EVENTS`.
    stops : tuple of (float, float)
        v1: stops ``(position [m], dwell [s])`` (traffic lights, junctions): no height
        is asked of the truck there.
    dock : tuple of (float, float, float)
        v1: the destination dock ``(position [m], height [m] relative to normal level,
        dwell [s])``, a stop at which the truck must stand within the ramp tolerance of
        the dock height; empty: none.
    """

    name: str
    segments: tuple[tuple[float, str, float], ...]
    payload: str = "unladen"
    road_seed: int = 0
    wobble: float = 0.04
    wobble_seed: int = 0
    speeds: tuple[tuple[float, float], ...] = ()
    events: tuple[tuple[float, str, float], ...] = ()
    stops: tuple[tuple[float, float], ...] = ()
    dock: tuple[float, float, float] | tuple[()] = ()

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RouteSpec:
        """Inverse of :meth:`to_dict` (lists of lists as JSON gives them)."""
        d = dict(d)
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"route: unknown keys {sorted(unknown)}")
        for key in ("segments", "speeds", "events", "stops"):
            if key in d:
                d[key] = tuple(tuple(x) for x in d[key])
        if "dock" in d:
            d["dock"] = tuple(float(x) for x in d["dock"])
            if len(d["dock"]) not in (0, 3):
                raise ValueError(
                    f"route: dock {d['dock']!r} needs (position [m], height [m], dwell [s])"
                )
        return cls(**d)

    def validate(self, where: str | None = None) -> RouteSpec:
        """Check every field for a value the environment can drive; return ``self``.

        Parameters
        ----------
        where : str, optional
            Prefix of the error message (e.g. the file and the route's index in it);
            default ``route '<name>'``.

        Raises
        ------
        ValueError
            Naming the field, its value and the accepted range.
        """
        at = where or f"route {self.name!r}"

        def bad(key: str, value: Any, hint: str) -> ValueError:
            return ValueError(f"{at}: {key} = {value!r}: {hint}")

        def number(key: str, value: Any, lo: float, hi: float, hint: str) -> float:
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise bad(key, value, f"not a number; {hint}") from None
            if not (lo <= v <= hi):
                raise bad(key, value, hint)
            return v

        if not isinstance(self.name, str) or not self.name:
            raise bad("name", self.name, "give a non-empty string")
        if self.payload not in PAYLOADS:
            raise bad("payload", self.payload, f"use one of {', '.join(PAYLOADS)}")
        if not self.segments:
            raise bad("segments", self.segments, "give at least one (length [m], class, speed)")
        inf = math.inf
        v_lo, v_hi = SPEED_RANGE
        v_hint = (
            f"target speeds are m/s in [{v_lo:g}, {v_hi:g}] (80 km/h = 22.2 m/s; a stop "
            "is a 'stops' entry)"
        )
        for i, seg in enumerate(self.segments):
            if len(seg) != 3:
                raise bad(f"segments[{i}]", seg, "give (length [m], ISO class, speed [m/s])")
            number(f"segments[{i}] length", seg[0], 1e-6, inf, "a positive length in metres")
            if seg[1] not in CLASSES:
                raise bad(f"segments[{i}] class", seg[1], f"use one of {', '.join(CLASSES)}")
            if not self.speeds:  # v0: each class segment carries its own speed
                number(f"segments[{i}] speed", seg[2], v_lo, v_hi, v_hint)
        length = self.length
        if self.speeds:
            for i, sp in enumerate(self.speeds):
                if len(sp) != 2:
                    raise bad(f"speeds[{i}]", sp, "give (length [m], target speed [m/s])")
                number(f"speeds[{i}] length", sp[0], 1e-6, inf, "a positive length in metres")
                number(f"speeds[{i}] speed", sp[1], v_lo, v_hi, v_hint)
            covered = sum(float(sp[0]) for sp in self.speeds)
            if abs(covered - length) > 1e-6 * max(length, 1.0):
                raise bad(
                    "speeds",
                    f"{covered:g} m in all",
                    f"the speed pieces must cover the route's {length:g} m of segments",
                )
        number("wobble", self.wobble, 0.0, 0.3, "a relative speed variation in [0, 0.3]")
        for i, ev in enumerate(self.events):
            if len(ev) != 3:
                raise bad(f"events[{i}]", ev, "give (position [m], kind, size [m])")
            number(f"events[{i}] position", ev[0], 0.0, length, f"a position in [0, {length:g}] m")
            if ev[1] not in EVENTS:
                raise bad(f"events[{i}] kind", ev[1], f"use one of {', '.join(EVENTS)}")
            number(
                f"events[{i}] size", ev[2], 1e-6, EVENT_SIZE_MAX,
                f"a depth, height or gap in metres, at most {EVENT_SIZE_MAX:g} m",
            )  # fmt: skip
        for i, st in enumerate(self.stops):
            if len(st) != 2:
                raise bad(f"stops[{i}]", st, "give (position [m], dwell [s])")
            number(f"stops[{i}] position", st[0], 0.0, length, f"a position in [0, {length:g}] m")
            number(f"stops[{i}] dwell", st[1], 0.0, 3600.0, "a dwell in seconds, at most 3600")
        if self.dock:
            if len(self.dock) != 3:
                raise bad("dock", self.dock, "give (position [m], height [m], dwell [s])")
            pos = number("dock position", self.dock[0], 0.0, length, f"in [0, {length:g}] m")
            if length - pos > 1.0 + DOCK_BEFORE_END:
                raise bad(
                    "dock position",
                    self.dock[0],
                    f"the dock is the destination: put it {DOCK_BEFORE_END:g} m before the "
                    f"route end ({length - DOCK_BEFORE_END:g} m)",
                )
            lo, hi = DOCK_TRAVEL
            number(
                "dock height", self.dock[1], lo, hi,
                f"metres from normal level within the suspension travel [{lo:g}, {hi:g}]",
            )  # fmt: skip
            number("dock dwell", self.dock[2], 1e-6, 3600.0, "a dwell in seconds, at most 3600")
        return self

    @property
    def all_stops(self) -> tuple[tuple[float, float], ...]:
        """Every stop ``(position [m], dwell [s])``, the dock among them, in route order."""
        if not self.dock:
            return self.stops
        return tuple(sorted((*self.stops, (self.dock[0], self.dock[2]))))

    @property
    def length(self) -> float:
        """Route length [m]."""
        return float(sum(s[0] for s in self.segments))

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-serialisable)."""
        return asdict(self)


@dataclass(frozen=True)
class Route:
    """A realised route.

    Attributes
    ----------
    spec : RouteSpec
    dx : float
        Road grid spacing [m]; heights at ``x = i dx``.
    left, right : numpy.ndarray
        Road heights [m] of the two wheel tracks.
    x_ctrl : numpy.ndarray
        Front-axle position [m] at the start of every control step, one more than
        :attr:`n_steps` (the end of the last step).
    n_steps : int
        Control steps until the front axle reaches the route end.
    bounds : numpy.ndarray
        Segment start positions [m] and the route end.
    class_index : numpy.ndarray
        Class number (index in :data:`CLASSES`) per segment.
    """

    spec: RouteSpec
    dx: float
    left: np.ndarray
    right: np.ndarray
    x_ctrl: np.ndarray
    n_steps: int
    bounds: np.ndarray
    class_index: np.ndarray = field(repr=False)

    @property
    def x0(self) -> float:
        """Position of the first road sample [m] (a route's grid starts at 0)."""
        return 0.0

    @property
    def x_end(self) -> float:
        """Position of the last road sample [m]."""
        return self.dx * (self.left.size - 1)

    def class_at(self, x: float) -> int:
        """True road class number at position ``x`` [m]."""
        i = int(np.searchsorted(self.bounds, x, side="right")) - 1
        return int(self.class_index[min(max(i, 0), self.class_index.size - 1)])

    def worst_class(self, x0: float, x1: float) -> int:
        """Roughest class number on ``[x0, x1]`` [m]."""
        i0 = int(np.searchsorted(self.bounds, x0, side="right")) - 1
        i1 = int(np.searchsorted(self.bounds, x1, side="right")) - 1
        n = self.class_index.size
        return int(self.class_index[min(max(i0, 0), n - 1) : min(max(i1, 0), n - 1) + 1].max())


def _real(value: Any) -> bool:
    """A real number (numpy scalars too), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def episode_seed(seed: int, name: str) -> int:
    """Seed of the episode on route ``name`` in an evaluation with ``seed``.

    ``numpy.random.SeedSequence`` of the seed and the CRC-32 of the name: the same for
    a route whatever else is driven beside it or in which order, different between
    routes and between seeds, and stable across Python versions and processes."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(str(name).encode("utf-8"))])
    return int(ss.generate_state(1)[0])


def check_draw_options(
    class_probs: Mapping[str, float] | None = None,
    class_speeds: Mapping[str, Sequence[float]] | None = None,
    segment_length: Sequence[float] | None = None,
    wobble: float | None = None,
    who: str = "sample_route",
) -> None:
    """Clear errors for the options of :func:`sample_route` / :func:`sample_route_v1`
    (the env checks its route options with this too, at construction).

    ``class_probs`` per class [-] (empty or None: the defaults), ``class_speeds`` (low,
    high) [km/h] per class, ``segment_length`` (shortest, longest) [m], ``wobble`` [-];
    None skips an option. ``who`` prefixes the message (e.g. ``"RideHeight"``).
    """
    if segment_length is not None:
        seg = segment_length
        if not (
            len(seg) == 2 and all(_real(x) and np.isfinite(x) for x in seg) and 0 < seg[0] <= seg[1]
        ):
            raise ValueError(
                f"{who} segment_length {seg!r} m: give (shortest, longest) with "
                "0 < shortest <= longest, e.g. (300.0, 1200.0)"
            )
    if wobble is not None and not (_real(wobble) and 0.0 <= wobble <= 0.3):
        raise ValueError(f"{who} speed_wobble {wobble!r}: a relative speed variation in [0, 0.3]")
    if class_probs is None:
        return
    for c, p in class_probs.items():
        if c not in CLASSES:
            raise ValueError(f"{who} class_probs: unknown class {c!r}; use {', '.join(CLASSES)}")
        if not (_real(p) and np.isfinite(p) and p >= 0):
            raise ValueError(f"{who} class_probs[{c!r}] = {p!r}: give a finite number >= 0")
    if not any(p > 0 for p in class_probs.values()):
        raise ValueError(
            f"{who} class_probs {dict(class_probs)!r}: give at least one class a positive "
            "probability"
        )
    if class_speeds is None:
        return
    v_hi = 3.6 * SPEED_RANGE[1]
    for c, sp in class_speeds.items():
        if c not in CLASSES:
            raise ValueError(f"{who} class_speeds: unknown class {c!r}; use {', '.join(CLASSES)}")
        if not (
            len(sp) == 2
            and all(_real(x) and np.isfinite(x) for x in sp)
            and max(3.6 * SPEED_RANGE[0], 1e-3) <= sp[0] <= sp[1] <= v_hi
        ):
            raise ValueError(
                f"{who} class_speeds[{c!r}] = {sp!r} km/h: give (low, high) with "
                f"0 < low <= high <= {v_hi:g} km/h"
            )
    missing = [c for c, p in class_probs.items() if p > 0 and c not in class_speeds]
    if missing:
        raise ValueError(
            f"{who} class_speeds: no speed range for class(es) {missing} that class_probs "
            "draws; give (low, high) km/h for each"
        )


def _class_draw(probs: Mapping[str, float], length: float) -> tuple[list[str], np.ndarray]:
    """Classes with a positive probability and their normalised probabilities."""
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"route length {length!r} m: give a positive number of metres")
    names = [c for c in CLASSES if probs.get(c, 0.0) > 0]
    p = np.array([probs[c] for c in names], dtype=float)
    return names, p / p.sum()


def sample_route(
    rng: np.random.Generator,
    *,
    length: float = 5000.0,
    payloads: Sequence[str] = ("unladen", "part_load", "laden_40t"),
    class_probs: Mapping[str, float] | None = None,
    class_speeds: Mapping[str, Sequence[float]] | None = None,
    segment_length: Sequence[float] = (300.0, 1200.0),
    wobble: float = 0.04,
    name: str = "random",
) -> RouteSpec:
    """Draw a route from ``rng``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness.
    length : float
        Route length [m].
    payloads : sequence of str
        Payload presets drawn uniformly.
    class_probs : mapping, optional
        Probability per ISO class (default :data:`DEFAULT_CLASS_PROBS`).
    class_speeds : mapping, optional
        Target speed range [km/h] per class (default :data:`DEFAULT_CLASS_SPEEDS`).
    segment_length : (float, float)
        Range of segment lengths [m], drawn uniformly.
    wobble : float
        Relative amplitude of the slow speed variation [-].
    name : str
        Label of the route.

    Returns
    -------
    RouteSpec
    """
    probs = dict(class_probs or DEFAULT_CLASS_PROBS)
    speeds = dict(class_speeds or DEFAULT_CLASS_SPEEDS)
    check_draw_options(probs, speeds, segment_length, wobble)
    names, p = _class_draw(probs, length)
    lo, hi = float(segment_length[0]), float(segment_length[1])
    segs: list[tuple[float, str, float]] = []
    total = 0.0
    while total < length - 1e-9:
        seg_len = min(float(rng.uniform(lo, hi)), length - total)
        if length - total - seg_len < 0.5 * lo:  # no sliver at the end
            seg_len = length - total
        cls = names[int(rng.choice(len(names), p=p))]
        v_lo, v_hi = speeds[cls]
        v = float(rng.uniform(v_lo, v_hi)) / 3.6
        segs.append((seg_len, cls, v))
        total += seg_len
    payload = str(payloads[int(rng.integers(len(payloads)))])
    road_seed = int(rng.integers(2**62))
    wobble_seed = int(rng.integers(2**62))
    return RouteSpec(name, tuple(segs), payload, road_seed, float(wobble), wobble_seed)


def sample_route_v1(
    rng: np.random.Generator,
    *,
    length: float = 3000.0,
    payloads: Sequence[str] = ("unladen", "part_load", "laden_40t"),
    class_probs: Mapping[str, float] | None = None,
    wobble: float = 0.04,
    name: str = "random",
) -> RouteSpec:
    """Draw a v1 route: class, speed, events and stops drawn independently.

    Class segments (:data:`V1_CLASS_LENGTH`, :data:`V1_CLASS_PROBS`) and road-type
    speed segments (:data:`ROAD_TYPES`) are two independent sequences; events
    (:data:`EVENTS`) and stops fall on the road types where they occur. The first
    150 m carry no event or stop (start-up). The route ends at a dock
    (:data:`DOCK_RANGE`, :data:`DOCK_NORMAL_SHARE`), drawn after everything else, so
    the roads, speeds, events and stops are those drawn without it.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness.
    length : float
        Route length [m].
    payloads : sequence of str
        Payload presets drawn uniformly.
    class_probs : mapping, optional
        Probability per ISO class (default :data:`V1_CLASS_PROBS`).
    wobble : float
        Relative amplitude of the slow speed variation [-].
    name : str
        Label of the route.

    Returns
    -------
    RouteSpec
    """
    probs = dict(class_probs or V1_CLASS_PROBS)
    check_draw_options(probs, wobble=wobble, who="sample_route_v1")
    names, p = _class_draw(probs, length)
    segs: list[tuple[float, str, float]] = []
    total = 0.0
    lo, hi = V1_CLASS_LENGTH
    while total < length - 1e-9:
        seg_len = min(float(rng.uniform(lo, hi)), length - total)
        if length - total - seg_len < 0.5 * lo:
            seg_len = length - total
        segs.append((seg_len, names[int(rng.choice(len(names), p=p))], 0.0))
        total += seg_len
    types = list(ROAD_TYPES)
    tw = np.array([ROAD_TYPES[t][2] for t in types])
    tw /= tw.sum()
    speeds: list[tuple[float, float]] = []
    events: list[tuple[float, str, float]] = []
    stops: list[tuple[float, float]] = []
    total = 0.0
    while total < length - 1e-9:
        kind = types[int(rng.choice(len(types), p=tw))]
        (v_lo, v_hi), (l_lo, l_hi), _ = ROAD_TYPES[kind]
        seg_len = min(float(rng.uniform(l_lo, l_hi)), length - total)
        if length - total - seg_len < 0.5 * l_lo:
            seg_len = length - total
        speeds.append((seg_len, float(rng.uniform(v_lo, v_hi)) / 3.6))
        for ev in EVENTS:
            if kind not in _EVENT_TYPES[ev]:
                continue
            for _ in range(int(rng.poisson(_EVENT_RATE[ev] * seg_len / 1e3))):
                pos = total + float(rng.uniform(0.0, seg_len))
                size = {
                    "pothole": rng.uniform(0.02, 0.05),
                    "expansion_joint": rng.uniform(0.010, 0.020),
                    "speed_bump": rng.uniform(0.05, 0.08),
                    "railway_crossing": rng.uniform(0.01, 0.025),
                }[ev]
                events.append((pos, ev, float(size)))
        for _ in range(int(rng.poisson(_STOP_RATE.get(kind, 0.0) * seg_len / 1e3))):
            stops.append(
                (total + float(rng.uniform(0.0, seg_len)), float(rng.uniform(*_STOP_DWELL)))
            )
        total += seg_len
    keep = lambda pos: 150.0 <= pos <= length - 30.0  # noqa: E731
    events = sorted(e for e in events if keep(e[0]))
    stops = sorted(s for s in stops if keep(s[0]))
    payload = str(payloads[int(rng.integers(len(payloads)))])
    road_seed = int(rng.integers(2**62))
    wobble_seed = int(rng.integers(2**62))
    at_normal = float(rng.random()) < DOCK_NORMAL_SHARE
    height = round(float(rng.uniform(*DOCK_RANGE)), 3)
    dock = (
        length - DOCK_BEFORE_END,
        0.0 if at_normal else height,
        float(rng.uniform(*_DOCK_DWELL)),
    )
    return RouteSpec(
        name,
        tuple(segs),
        payload,
        road_seed,
        float(wobble),
        wobble_seed,
        tuple(speeds),
        tuple(events),
        tuple(stops),
        dock,
    )


#: v1 frozen route sets: (first seed, number of routes, length [m]). Seeds are disjoint;
#: the test set is large enough for baseline differences to be resolved (see README).
V1_SETS: dict[str, tuple[int, int, float]] = {
    "train": (100_000, 200, 2000.0),
    "validation": (200_000, 16, 2000.0),
    "test": (300_000, 40, 2000.0),
}


@lru_cache(maxsize=4)
def route_set(name: str) -> tuple[RouteSpec, ...]:
    """The frozen v1 route set ``name`` (``train``, ``validation`` or ``test``).

    Route ``i`` is ``sample_route_v1(default_rng(seed0 + i))`` named ``v1-<set>-<i>``;
    payloads cycle through the three presets.
    """
    if name not in V1_SETS:
        raise KeyError(f"unknown route set {name!r}; known: {', '.join(V1_SETS)}")
    seed0, count, length = V1_SETS[name]
    payloads = PAYLOADS_CYCLE
    out = []
    for i in range(count):
        spec = sample_route_v1(
            np.random.default_rng(seed0 + i),
            length=length,
            payloads=(payloads[i % 3],),
            name=f"v1-{name}-{i:03d}",
        )
        out.append(spec)
    return tuple(out)


PAYLOADS_CYCLE = ("unladen", "part_load", "laden_40t")


def _speed_profile(spec: RouteSpec, x: np.ndarray) -> np.ndarray:
    """Speed [m/s] along ``x`` [m]: segment targets, slow wobble, acceleration limits."""
    pieces = spec.speeds or tuple((s[0], s[2]) for s in spec.segments)
    bounds = np.concatenate([[0.0], np.cumsum([p[0] for p in pieces])])
    targets = np.array([p[1] for p in pieces])
    idx = np.clip(np.searchsorted(bounds, x, side="right") - 1, 0, targets.size - 1)
    v = targets[idx]
    for pos, kind, _size in spec.events:
        # the driver slows for speed bumps and railway crossings
        limit = EVENT_SPEED.get(kind)
        if limit is not None:
            near = np.abs(x - pos) < 15.0
            v = np.where(near, np.minimum(v, limit), v)
    if spec.wobble > 0:
        wr = np.random.default_rng(spec.wobble_seed)
        lam = wr.uniform(200.0, 900.0, 3)
        ph = wr.uniform(0.0, 2 * np.pi, 3)
        w = np.sin(2 * np.pi * x[:, None] / lam + ph).sum(axis=1) / 3.0
        v = v * (1.0 + spec.wobble * w)
    v2 = np.maximum(v, 1.0) ** 2
    for pos, _dwell in spec.all_stops:
        v2 = np.where(np.abs(x - pos) < 0.5 * ROAD_DX + 1e-9, 0.0, v2)
    # Acceleration limit forward, braking limit backward, on v^2 (uniform acceleration
    # over distance): v2f[i] = min_j<=i (v2[j] + 2 a (x_i - x_j)), vectorised as a cummin.
    v2f = np.minimum.accumulate(v2 - 2 * ACCEL * x) + 2 * ACCEL * x
    v2b = (np.minimum.accumulate((v2 + 2 * DECEL * x)[::-1]))[::-1] - 2 * DECEL * x
    return np.sqrt(np.maximum(np.minimum(v2f, v2b), 0.0))


def realise(spec: RouteSpec, wheelbase: float, control_period: float) -> Route:
    """Generate the road and the front-axle trajectory of ``spec`` (validated first).

    Parameters
    ----------
    spec : RouteSpec
    wheelbase : float
        Truck wheelbase [m]: the front axle starts at ``x = wheelbase`` (rear axle at 0).
    control_period : float
        Environment step [s].

    Returns
    -------
    Route
    """
    spec.validate()
    road_spec = RoadSpec(
        segments=tuple(Segment(s[0], s[1]) for s in spec.segments),
        dx=ROAD_DX,
        n_max=4.0,
        events=tuple(ev for e in spec.events for ev in _road_events(*e)),
    )
    prof = generate(road_spec, seed=spec.road_seed)
    x = prof.x0 + prof.dx * np.arange(len(prof.left))
    # Flat and level where the truck starts (it starts in its static equilibrium on a
    # level road), then a raised-cosine fade-in of the roughness.
    a, b = wheelbase + 5.0, LEAD_IN
    ramp = np.clip((x - a) / (b - a), 0.0, 1.0)
    ramp = 0.5 - 0.5 * np.cos(np.pi * ramp)
    left = np.asarray(prof.left) * ramp
    right = np.asarray(prof.right) * ramp
    v = _speed_profile(spec, x)
    x_start, x_end = wheelbase, x[-1] - 1.0
    # Stops: the speed is 0 at one grid point; the dwell is added to the time there
    # (the truck creeps one grid cell, 0.1 m, during the dwell: below the ECU's
    # standstill speed).
    vmid = np.maximum(v[1:] + v[:-1], 1e-3)
    dt_cell = 2.0 * np.diff(x) / vmid
    for pos, dwell in spec.all_stops:
        dt_cell[min(max(round(pos / ROAD_DX), 0), dt_cell.size - 1)] += float(dwell)
    t_of_x = np.concatenate([[0.0], np.cumsum(dt_cell)])
    t_of_x -= np.interp(x_start, x, t_of_x)
    t_end = float(np.interp(x_end, x, t_of_x))
    n_steps = math.floor(t_end / control_period)
    x_ctrl = np.interp(control_period * np.arange(n_steps + 1), t_of_x, x)
    bounds = np.concatenate([[0.0], np.cumsum([s[0] for s in spec.segments])])
    cls = np.array([CLASSES.index(s[1]) for s in spec.segments])
    return Route(spec, float(prof.dx), left, right, x_ctrl, n_steps, bounds, cls)


def _frozen(
    name: str, seed: int, payload: str | None = None, length: float = 3000.0, **kwargs: Any
) -> RouteSpec:
    spec = sample_route(np.random.default_rng(seed), length=length, name=name, **kwargs)
    if payload is not None:
        spec = RouteSpec(
            name, spec.segments, payload, spec.road_seed, spec.wobble, spec.wobble_seed
        )
    return spec


def _build_frozen() -> dict[str, RouteSpec]:
    routes = {
        # Motorway: A/B at 80-88 km/h. Lowering pays and never reaches the bump stops.
        "smooth": _frozen(
            "smooth",
            7001,
            "laden_40t",
            class_probs={"A": 0.5, "B": 0.5},
            class_speeds={"A": (80.0, 88.0), "B": (80.0, 88.0)},
        ),
        # A worn trunk road driven fast: class C at 78-88 km/h with a slower class D
        # stretch. A speed-only rule lowers here and meets the bump stops.
        "rough": _frozen(
            "rough",
            7002,
            "unladen",
            class_probs={"C": 0.8, "D": 0.2},
            class_speeds={"C": (80.0, 88.0), "D": (45.0, 55.0)},
        ),
    }
    payloads = ("unladen", "part_load", "laden_40t")
    for i in range(12):
        # Held-out test routes: the default distribution, seeds never used in training.
        routes[f"test-{i:02d}"] = _frozen(f"test-{i:02d}", 90_000 + i, payloads[i % 3], 5000.0)
    return routes


#: Named frozen routes for ``reset(options={"route": name})``: ``smooth``, ``rough`` and
#: the held-out ``test-00`` .. ``test-11`` (5 km each, payloads cycled).
FROZEN_ROUTES: dict[str, RouteSpec] = _build_frozen()


def frozen_route(name: str) -> RouteSpec:
    """The frozen route ``name``: one of :data:`FROZEN_ROUTES` or ``v1-<set>-<i>``."""
    if name.startswith("v1-"):
        parts = name.split("-")
        if len(parts) == 3 and parts[1] in V1_SETS and parts[2].isdigit():
            specs = route_set(parts[1])
            if int(parts[2]) < len(specs):
                return specs[int(parts[2])]
    try:
        return FROZEN_ROUTES[name]
    except KeyError:
        raise KeyError(
            f"unknown route {name!r}; known: {', '.join(FROZEN_ROUTES)} and "
            f"v1-<set>-<i> for the sets {', '.join(f'{k} ({v[1]})' for k, v in V1_SETS.items())}"
        ) from None


def load_routes(path: str | Path) -> tuple[RouteSpec, ...]:
    """Read route specs from a JSON or TOML file, each validated.

    JSON: ``{"routes": [{...}, ...]}`` (as :func:`save_routes` writes) or a bare list of
    route dicts. TOML: one ``[[routes]]`` table per route. The keys are the fields of
    :class:`RouteSpec` (lengths and positions [m], speeds [m/s], heights [m], dwells
    [s]); unknown keys are errors. Route names must be unique (results are keyed by
    them).

    Parameters
    ----------
    path : str or Path
        ``.json`` or ``.toml`` file.

    Returns
    -------
    tuple of RouteSpec

    Raises
    ------
    ValueError
        Naming the file, the route (index and name), the key and its value.
    """
    p = Path(path)
    if p.suffix.lower() not in (".json", ".toml"):
        raise ValueError(f"{p}: route file must be .json or .toml (got {p.suffix or 'none'!r})")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ValueError(f"{p}: cannot read the route file ({e.strerror or e})") from None
    try:
        doc: Any = tomllib.loads(text) if p.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{p}: not valid {p.suffix[1:].upper()}: {e}") from None
    if isinstance(doc, Mapping):
        unknown = set(doc) - {"routes", "provenance"}
        if unknown:
            raise ValueError(
                f"{p}: unknown top-level keys {sorted(unknown)}; put each route in 'routes'"
            )
        doc = doc.get("routes")
    if not isinstance(doc, list) or not doc:
        raise ValueError(
            f"{p}: no routes; give a list of route tables under 'routes' "
            '(JSON: {"routes": [...]}, TOML: [[routes]])'
        )
    specs: list[RouteSpec] = []
    seen: dict[str, int] = {}
    for i, d in enumerate(doc):
        where = f"{p}: routes[{i}]"
        if not isinstance(d, Mapping):
            raise ValueError(f"{where}: a route is a table of RouteSpec fields, got {d!r}")
        if "name" in d:
            where += f" ({d['name']!r})"
        missing = {"name", "segments"} - set(d)
        if missing:
            raise ValueError(f"{where}: missing keys {sorted(missing)}")
        try:
            spec = RouteSpec.from_dict(d)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: {e}".replace(": route: ", ": ")) from None
        spec.validate(where)
        if spec.name in seen:
            raise ValueError(
                f"{where}: name {spec.name!r} also used by routes[{seen[spec.name]}]; "
                "route names must be unique"
            )
        seen[spec.name] = i
        specs.append(spec)
    return tuple(specs)


def save_routes(
    path: str | Path, specs: Sequence[RouteSpec], provenance: Mapping[str, Any] | None = None
) -> Path:
    """Write ``specs`` as JSON (atomically) for :func:`load_routes`; returns the path.

    ``provenance`` (e.g. :func:`truckroad_sim.provenance.provenance`) is stored beside
    the routes. Seeds are integers, so the routes replay bit for bit.
    """
    from truckroad_sim.io import atomic_write_json

    for s in specs:
        s.validate()
    doc: dict[str, Any] = {"routes": [s.to_dict() for s in specs]}
    if provenance is not None:
        doc = {"provenance": dict(provenance), **doc}
    return atomic_write_json(path, doc)
