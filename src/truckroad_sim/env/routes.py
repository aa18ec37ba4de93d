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

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from truckroad_sim.road import RoadSpec, Segment, generate

__all__ = [
    "CLASSES",
    "DEFAULT_CLASS_PROBS",
    "DEFAULT_CLASS_SPEEDS",
    "FROZEN_ROUTES",
    "Route",
    "RouteSpec",
    "frozen_route",
    "realise",
    "sample_route",
]

#: Road classes the environment draws (index = class number used in ``info``).
CLASSES = ("A", "B", "C", "D", "E")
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
    """

    name: str
    segments: tuple[tuple[float, str, float], ...]
    payload: str = "unladen"
    road_seed: int = 0
    wobble: float = 0.04
    wobble_seed: int = 0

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
    names = [c for c in CLASSES if probs.get(c, 0.0) > 0]
    p = np.array([probs[c] for c in names], dtype=float)
    p /= p.sum()
    segs: list[tuple[float, str, float]] = []
    total = 0.0
    lo, hi = float(segment_length[0]), float(segment_length[1])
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


def _speed_profile(spec: RouteSpec, x: np.ndarray) -> np.ndarray:
    """Speed [m/s] along ``x`` [m]: segment targets, slow wobble, acceleration limits."""
    bounds = np.concatenate([[0.0], np.cumsum([s[0] for s in spec.segments])])
    targets = np.array([s[2] for s in spec.segments])
    idx = np.clip(np.searchsorted(bounds, x, side="right") - 1, 0, targets.size - 1)
    v = targets[idx]
    if spec.wobble > 0:
        wr = np.random.default_rng(spec.wobble_seed)
        lam = wr.uniform(200.0, 900.0, 3)
        ph = wr.uniform(0.0, 2 * np.pi, 3)
        w = np.sin(2 * np.pi * x[:, None] / lam + ph).sum(axis=1) / 3.0
        v = v * (1.0 + spec.wobble * w)
    v2 = np.maximum(v, 1.0) ** 2
    # Acceleration limit forward, braking limit backward, on v^2 (uniform acceleration
    # over distance): v2f[i] = min_j<=i (v2[j] + 2 a (x_i - x_j)), vectorised as a cummin.
    v2f = np.minimum.accumulate(v2 - 2 * ACCEL * x) + 2 * ACCEL * x
    v2b = (np.minimum.accumulate((v2 + 2 * DECEL * x)[::-1]))[::-1] - 2 * DECEL * x
    return np.sqrt(np.minimum(v2f, v2b))


def realise(spec: RouteSpec, wheelbase: float, control_period: float) -> Route:
    """Generate the road and the front-axle trajectory of ``spec``.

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
    road_spec = RoadSpec(
        segments=tuple(Segment(s[0], s[1]) for s in spec.segments), dx=ROAD_DX, n_max=4.0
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
    t_of_x = np.concatenate([[0.0], np.cumsum(2.0 * np.diff(x) / (v[1:] + v[:-1]))])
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
    """The frozen route ``name`` (one of :data:`FROZEN_ROUTES`)."""
    try:
        return FROZEN_ROUTES[name]
    except KeyError:
        raise KeyError(f"unknown route {name!r}; known: {', '.join(FROZEN_ROUTES)}") from None
