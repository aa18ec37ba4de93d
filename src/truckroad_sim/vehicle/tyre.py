"""Tyre footprint (enveloping) as an effective road profile, and tyre damping input.

A point-contact tyre follows every feature of the road, so it drops fully into a hole
shorter than its contact patch and hits the far edge as a step. A real tyre bridges such a
hole with its footprint and envelopes a short cleat. The standard semi-empirical remedy is
to feed the point-contact tyre with an *effective road profile* obtained by a geometric
filter (Zegelaar 1998; Schmeitz 2004, "A semi-empirical three-dimensional model of the
pneumatic tyre rolling over arbitrarily uneven road surfaces", TU Delft thesis): a rigid
cam with the shape of the tyre's outer contour rides on the road, and two such cams a
distance ``l_s`` apart ("tandem") give the effective height as the mean of their heights.

Cam: a super-ellipse with semi-axes ``a_e`` (along the road) and ``b_e`` (vertical) and
exponent ``c_e``; its lower contour lies ``z(s) = b_e (1 - (1 - |s / a_e|^c_e)^(1 / c_e))``
above its lowest point at offset ``s``. A cam resting on the road at ``x`` has its lowest
point at ``h_cam(x) = max_{|s| <= a_e} [road(x + s) - z(s)]``. With ``a_e = b_e = R`` and
``c_e = 2`` the cam is the rigid wheel of radius ``R``: it sinks into a hole of length
``L`` (shorter than ``2 R``) by at most ``R - sqrt(R^2 - (L / 2)^2)``
(:func:`rigid_wheel_depth`). The tandem of two such cams sinks by at most half of that
into a hole shorter than ``l_s`` (only one cam is over it at a time).

Everything here is a pure, vectorised function of road heights on a uniform grid: one numpy
pass per cam offset sample, no Python loop over road samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "HEAVY_TRUCK_TYRE_DAMPING",
    "TyreFootprint",
    "WheelRoad",
    "cam_contour",
    "effective_profile",
    "rigid_wheel_depth",
    "tyre_ctrl",
]

#: Vertical damping [Ns/m] per single tyre / dual pair of a heavy truck [E]: about 5 % of the
#: critical damping of the wheel-hop mode (tyre rate 0.9 / 1.7 MN/m, 325 / 600 kg unsprung
#: per side). Radial truck tyres damp weakly; the road-damage literature (e.g. Cebon,
#: Handbook of Vehicle-Road Interaction, 1999) uses values of a few kNs/m per tyre.
HEAVY_TRUCK_TYRE_DAMPING = {"front": 1.7e3, "rear": 3.2e3}


@dataclass(frozen=True)
class TyreFootprint:
    """Switch and parameters of the enveloping (effective road) model.

    Parameters
    ----------
    model : {"point", "rigid", "tandem"}
        ``"point"`` (default): the road itself, today's point contact. ``"rigid"``: one cam
        centred under the wheel. ``"tandem"``: two cams ``tandem_spacing`` apart (Schmeitz
        2004), the effective height being their mean.
    contact_length : float
        Contact patch length 2a [m] [E] (315/80R22.5 at its rated load: about 0.2-0.25 m).
    spacing_ratio : float
        Tandem cam spacing ``l_s`` as a fraction of the contact length [-] [E]; Schmeitz
        found ``l_s`` somewhat below the contact length.
    cam_length_ratio, cam_height_ratio : float
        Cam semi-axes ``a_e``, ``b_e`` as fractions of the tyre radius [-]; 1, 1 with
        ``cam_exponent`` 2 is the rigid wheel (the default, the geometric bound).
    cam_exponent : float
        Super-ellipse exponent ``c_e`` [-] (2: ellipse).
    """

    model: Literal["point", "rigid", "tandem"] = "point"
    contact_length: float = 0.22
    spacing_ratio: float = 0.8
    cam_length_ratio: float = 1.0
    cam_height_ratio: float = 1.0
    cam_exponent: float = 2.0

    def __post_init__(self) -> None:
        if self.model not in ("point", "rigid", "tandem"):
            raise ValueError(
                f"TyreFootprint.model = {self.model!r}: use 'point', 'rigid' or 'tandem'"
            )
        for name in (
            "contact_length",
            "spacing_ratio",
            "cam_length_ratio",
            "cam_height_ratio",
            "cam_exponent",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TyreFootprint.{name} = {v!r} must be a positive number")

    @property
    def enabled(self) -> bool:
        """False for the point contact (the road is used as it is)."""
        return self.model != "point"

    @property
    def tandem_spacing(self) -> float:
        """Distance ``l_s`` between the two cams [m]."""
        return self.spacing_ratio * self.contact_length


def rigid_wheel_depth(length: ArrayLike, radius: float) -> NDArray[np.float64]:
    """Deepest a rigid wheel of radius ``radius`` [m] sinks into a hole of ``length`` [m].

    ``d = R - sqrt(R^2 - (L / 2)^2)`` for ``L < 2 R`` (the wheel rests on both edges);
    ``R`` beyond (the wheel reaches any bottom). Holes shallower than ``d`` are followed to
    their bottom.
    """
    half = 0.5 * np.asarray(length, dtype=float)
    return np.where(half < radius, radius - np.sqrt(np.maximum(radius**2 - half**2, 0.0)), radius)


def cam_contour(s: ArrayLike, a_e: float, b_e: float, c_e: float) -> NDArray[np.float64]:
    """Height [m] of the cam's lower contour above its lowest point at offset ``s`` [m].

    ``inf`` outside ``|s| <= a_e`` (the cam does not reach there).
    """
    u = np.abs(np.asarray(s, dtype=float)) / a_e
    with np.errstate(invalid="ignore"):
        z = b_e * (1.0 - np.power(np.clip(1.0 - u**c_e, 0.0, None), 1.0 / c_e))
    return np.where(u <= 1.0, z, np.inf)


def _cam_follower(h: NDArray[np.float64], dx: float, a_e: float, b_e: float, c_e: float):
    """``max_s [h(x + s) - z(s)]`` on the grid (edges padded with the end values)."""
    k = int(np.floor(a_e / dx))
    offsets = np.arange(-k, k + 1)
    z = cam_contour(offsets * dx, a_e, b_e, c_e)
    n = h.size
    padded = np.concatenate([np.full(k, h[0]), h, np.full(k, h[-1])])
    out = np.full(n, -np.inf)
    # One vectorised pass per cam offset (2k + 1 of them), none per road sample.
    for j, zj in zip(offsets, z, strict=True):
        np.maximum(out, padded[k + j : k + j + n] - zj, out=out)
    return out


def effective_profile(
    heights: ArrayLike, dx: float, radius: float, footprint: TyreFootprint
) -> NDArray[np.float64]:
    """Effective (enveloped) road profile seen by the point-contact tyre.

    Parameters
    ----------
    heights : array_like, shape (n,) or (..., n)
        Road heights [m] on a uniform grid of spacing ``dx`` (last axis).
    dx : float
        Grid spacing [m].
    radius : float
        Unloaded tyre radius R [m]; the cam semi-axes scale with it.
    footprint : TyreFootprint
        Model and parameters; ``"point"`` returns the heights unchanged (a copy).

    Returns
    -------
    numpy.ndarray
        Effective height [m] at the same grid points, same shape. It never exceeds the
        highest road point under the cam and a hole of length ``L`` is entered by at most
        :func:`rigid_wheel_depth` ``(L, R)`` (half of it for the tandem with ``L < l_s``).
    """
    h = np.asarray(heights, dtype=float)
    if not (np.isfinite(dx) and dx > 0):
        raise ValueError(f"effective_profile: dx = {dx!r} must be positive")
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"effective_profile: radius = {radius!r} must be positive")
    if not footprint.enabled:
        return h.copy()
    if h.ndim > 1:
        flat = h.reshape(-1, h.shape[-1])
        return np.stack([effective_profile(r, dx, radius, footprint) for r in flat]).reshape(
            h.shape
        )
    a_e = footprint.cam_length_ratio * radius
    b_e = footprint.cam_height_ratio * radius
    cam = _cam_follower(h, dx, a_e, b_e, footprint.cam_exponent)
    if footprint.model == "rigid":
        return cam
    # Tandem: cams at x - l_s / 2 and x + l_s / 2 (fractional offsets interpolated).
    x = np.arange(h.size) * dx
    half = 0.5 * footprint.tandem_spacing
    return 0.5 * (np.interp(x - half, x, cam) + np.interp(x + half, x, cam))


def tyre_ctrl(
    road: NDArray[np.float64],
    road_rate: NDArray[np.float64],
    stiffness: NDArray[np.float64] | float,
    damping: NDArray[np.float64] | float,
) -> NDArray[np.float64]:
    """ctrl of the tyre actuators that makes the tyre damping act on the relative velocity.

    The MJCF tyre force is ``kt (ctrl - x + d0) - ct x_dot``; a tyre damper acts on the
    deflection rate ``r_dot - x_dot``, so ``ctrl = r + (ct / kt) r_dot``.

    Parameters
    ----------
    road, road_rate : numpy.ndarray
        Road height [m] under each wheel and its time derivative [m/s] (``v dr/dx``).
    stiffness, damping : float or numpy.ndarray
        Tyre rate kt [N/m] and damping ct [Ns/m], broadcast against the wheel axis.
    """
    ratio = np.asarray(damping, dtype=float) / np.asarray(stiffness, dtype=float)
    if not np.any(ratio):
        return road
    return road + ratio * road_rate


class WheelRoad:
    """Road input of the wheels of a drive: effective heights and the tyre ctrl.

    Built once per drive: each wheel track is filtered by :func:`effective_profile` with
    its tyre's radius (axles with different tyres differ), so the per-step work stays one
    interpolation per wheel. The tractor's four wheels are two axles, front and rear
    (:meth:`heights`, :meth:`ctrl`); a semitrailer's axles are another instance with one
    entry per trailer axle (:meth:`heights_at`, :meth:`ctrl_at` with their offsets).

    Parameters
    ----------
    x0, dx : float
        Profile grid start and spacing [m].
    left, right : numpy.ndarray
        Road heights [m] of the two wheel tracks.
    radii : tuple of float
        Tyre radius [m] of each axle (front and rear for the tractor).
    footprint : TyreFootprint
    stiffness, damping : tuple of float
        Tyre rate [N/m] and damping [Ns/m] (per side) of each axle.
    """

    def __init__(
        self,
        x0: float,
        dx: float,
        left: ArrayLike,
        right: ArrayLike,
        radii: tuple[float, ...],
        footprint: TyreFootprint,
        stiffness: tuple[float, ...],
        damping: tuple[float, ...],
    ) -> None:
        if not len(radii) == len(stiffness) == len(damping) >= 1:
            raise ValueError(
                f"WheelRoad: one radius, stiffness and damping per axle, got {len(radii)}, "
                f"{len(stiffness)} and {len(damping)}"
            )
        left = np.asarray(left, dtype=float)
        right = np.asarray(right, dtype=float)
        self.x0, self.dx = float(x0), float(dx)
        self.xs = self.x0 + self.dx * np.arange(left.size)
        # One filtered pair of tracks per distinct radius (a trailer's axles share theirs).
        cache: dict[float, list[NDArray[np.float64]]] = {}
        tracks = []
        for radius in radii:
            if float(radius) not in cache:
                cache[float(radius)] = [
                    effective_profile(h, dx, radius, footprint) for h in (left, right)
                ]
            tracks += cache[float(radius)]
        # left, right of each axle in turn (FL, FR, RL, RR for the tractor)
        self.tracks = tracks
        self.ratio = np.repeat(np.asarray(damping, float) / np.asarray(stiffness, float), 2)
        self.damped = bool(np.any(self.ratio))
        self.slopes = [np.diff(t) / self.dx for t in tracks] if self.damped else []

    def _wheel_x(self, x_front: ArrayLike, offsets: ArrayLike) -> list[NDArray[np.float64]]:
        x_front = np.asarray(x_front, dtype=float)
        offsets = np.asarray(offsets, dtype=float)
        if offsets.size * 2 != len(self.tracks):
            raise ValueError(
                f"WheelRoad of {len(self.tracks) // 2} axle(s) given {offsets.size} offsets"
            )
        return [x_front - off for off in offsets for _ in (0, 1)]

    def heights_at(self, x_front: ArrayLike, offsets: ArrayLike) -> NDArray[np.float64]:
        """Effective road height [m] under each wheel, shape (n, 2 a).

        ``offsets`` [m]: each axle's distance behind the front axle, at ``x_front`` [m].
        """
        xs = self._wheel_x(x_front, offsets)
        return np.stack(
            [np.interp(x, self.xs, t) for x, t in zip(xs, self.tracks, strict=True)], axis=-1
        )

    def ctrl_at(
        self,
        road: NDArray[np.float64],
        x_front: ArrayLike,
        speed: ArrayLike,
        offsets: ArrayLike,
    ) -> NDArray[np.float64]:
        """Tyre actuator ctrl for the heights ``road`` (n, 2 a) (adds the damping term)."""
        if not self.damped:
            return road
        v = np.asarray(speed, dtype=float)
        n = self.xs.size
        rate = np.empty_like(road)
        for i, (x, sl) in enumerate(zip(self._wheel_x(x_front, offsets), self.slopes, strict=True)):
            # slope of the interpolated segment holding x: the exact d/dx of `heights`
            seg = np.clip(np.floor((x - self.x0) / self.dx).astype(int), 0, n - 2)
            rate[:, i] = sl[seg] * v
        return tyre_ctrl(road, rate, 1.0, self.ratio)

    def heights(self, x_front: ArrayLike, wheelbase: float) -> NDArray[np.float64]:
        """Effective road height [m] under FL, FR, RL, RR of the tractor, shape (n, 4)."""
        return self.heights_at(x_front, (0.0, wheelbase))

    def ctrl(
        self, road: NDArray[np.float64], x_front: ArrayLike, speed: ArrayLike, wheelbase: float
    ) -> NDArray[np.float64]:
        """Tyre actuator ctrl of the tractor's four wheels for the heights ``road`` (n, 4)."""
        return self.ctrl_at(road, x_front, speed, (0.0, wheelbase))
