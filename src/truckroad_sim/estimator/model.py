"""Suspension frequency responses: the thesis quarter-car and tabulated data.

The quarter-car (Lundström 2009, section 3.1.1, with the erratum ``B[3] = kt/Mus``)
has states ``x = [x_s, x_s', x_us, x_us']``, input the road height ``u`` [m] and
output the suspension deflection ``y = x_us - x_s`` [m] (the level signal; its sign
does not matter to any PSD). Its transfer function, derived from
``G(s) = C (sI - A)^-1 B`` (the thesis's printed equation 6.4 is garbled), is::

                         Ms kt s^2
    G(s) = -----------------------------------------------------------------
           Ms Mus s^4 + c (Ms + Mus) s^3 + (Ms ks + Ms kt + Mus ks) s^2
                      + c kt s + ks kt

Anything with a ``response(f)`` method returning the complex frequency response at
``f`` [Hz] can be used by the estimator (:class:`FrequencyResponse`), for example a
:class:`TabulatedResponse` identified from the MuJoCo truck.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from truckroad_sim.thesis import THESIS_QUARTER_CAR as _T

__all__ = [
    "PARAMETERS",
    "FrequencyResponse",
    "QuarterCar",
    "TabulatedResponse",
]

#: Names of the quarter-car parameters, in the order of thesis chapter 6.
PARAMETERS: tuple[str, ...] = ("ms", "mus", "c", "ks", "kt")


@runtime_checkable
class FrequencyResponse(Protocol):
    """What the estimator needs from a suspension model."""

    def response(self, f: ArrayLike) -> NDArray[np.complex128]:
        """Complex response from road height to level signal at ``f`` [Hz] (NaN where unknown)."""
        ...


@dataclass(frozen=True)
class QuarterCar:
    """The thesis quarter-car model (table 3.1 defaults).

    Parameters
    ----------
    ms : float
        Sprung mass [kg] (half the axle load in the thesis: 2591 kg).
    mus : float
        Unsprung mass [kg] (600 kg).
    ks : float
        Suspension stiffness [N/m] (297.49 N/mm).
    kt : float
        Tyre stiffness [N/m] (1700 N/mm).
    c : float
        Damping coefficient [N s/m] (31835 N s/m).
    """

    ms: float = _T["ms"]
    mus: float = _T["mus"]
    ks: float = _T["ks"]
    kt: float = _T["kt"]
    c: float = _T["c"]

    def __post_init__(self) -> None:
        for name in PARAMETERS:
            value = getattr(self, name)
            if not (
                isinstance(value, int | float | np.floating) and value > 0 and np.isfinite(value)
            ):
                raise ValueError(
                    f"quarter-car parameter {name} must be a positive finite number (SI units: "
                    f"kg, N/m, N s/m), got {value!r}"
                )

    @classmethod
    def from_axle_load(
        cls, axle_load: float, *, subtract_unsprung: bool = False, **kwargs: float
    ) -> QuarterCar:
        """The quarter-car for an axle load [kg] (as the CAN bus reports it).

        The thesis takes ``Ms`` as half the axle load (section 3.1.1: 2591 kg for about
        5100-5200 kg); with ``subtract_unsprung`` the unsprung mass is taken off first.
        Other parameters are passed through.
        """
        if not (axle_load > 0 and math.isfinite(axle_load)):
            raise ValueError(f"axle load must be a positive number of kg, got {axle_load!r}")
        mus = kwargs.pop("mus", cls.mus)
        ms = axle_load / 2.0 - (mus if subtract_unsprung else 0.0)
        if ms <= 0:
            raise ValueError(
                f"axle load {axle_load:g} kg leaves no sprung mass after subtracting the "
                f"unsprung {mus:g} kg per side"
            )
        return cls(ms=ms, mus=mus, **kwargs)

    def with_(self, **changes: float) -> QuarterCar:
        """A copy with some parameters changed."""
        return replace(self, **changes)

    def scaled(self, name: str, factor: float) -> QuarterCar:
        """A copy with parameter ``name`` multiplied by ``factor``."""
        if name not in PARAMETERS:
            raise ValueError(f"unknown parameter {name!r}: use one of {', '.join(PARAMETERS)}")
        return replace(self, **{name: getattr(self, name) * factor})

    # ------------------------------------------------------------ state space

    def state_space(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Matrices ``A (4x4), B (4x1), C (1x4), D (1x1)`` of section 3.1.1 (``B`` corrected)."""
        ms, mus, ks, kt, c = self.ms, self.mus, self.ks, self.kt, self.c
        A = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-ks / ms, -c / ms, ks / ms, c / ms],
                [0.0, 0.0, 0.0, 1.0],
                [ks / mus, c / mus, -(ks + kt) / mus, -c / mus],
            ]
        )
        B = np.array([[0.0], [0.0], [0.0], [kt / mus]])
        C = np.array([[-1.0, 0.0, 1.0, 0.0]])
        D = np.zeros((1, 1))
        return A, B, C, D

    def transfer_function(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Numerator and denominator coefficients of ``G(s)``, highest power first."""
        ms, mus, ks, kt, c = self.ms, self.mus, self.ks, self.kt, self.c
        num = np.array([ms * kt, 0.0, 0.0])
        den = np.array([ms * mus, c * (ms + mus), ms * ks + ms * kt + mus * ks, c * kt, ks * kt])
        return num, den

    def zpk(self) -> tuple[NDArray[np.complex128], NDArray[np.complex128], float]:
        """Zeros (a double zero at s = 0), poles [rad/s] and gain ``kt / Mus`` of ``G(s)``."""
        _, den = self.transfer_function()
        return np.zeros(2, complex), np.roots(den).astype(complex), self.kt / self.mus

    def poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A`` [rad/s], sorted by increasing magnitude."""
        A = self.state_space()[0]
        ev = np.linalg.eigvals(A)
        return ev[np.argsort(np.abs(ev), kind="stable")]

    def damped_frequencies(self) -> NDArray[np.float64]:
        """Damped natural frequencies ``|Im p| / 2 pi`` [Hz] of the two modes (body, wheel hop)."""
        p = self.poles()
        return np.unique(np.round(np.abs(p.imag) / (2 * np.pi), 12))

    def damping_ratios(self) -> NDArray[np.float64]:
        """Damping ratios ``-Re p / |p|`` of the two modes (body, wheel hop)."""
        p = self.poles()
        p = p[p.imag > 0]
        p = p[np.argsort(np.abs(p))]
        return -p.real / np.abs(p)

    # ------------------------------------------------------- frequency response

    def response(self, f: ArrayLike) -> NDArray[np.complex128]:
        """Complex ``G(i 2 pi f)`` from road height to deflection at ``f`` [Hz]."""
        s = 2j * np.pi * np.asarray(f, dtype=float)
        num, den = self.transfer_function()
        return np.polyval(num, s) / np.polyval(den, s)

    def response_state_space(self, f: ArrayLike) -> NDArray[np.complex128]:
        """``C (sI - A)^-1 B`` evaluated by linear solves (a check on :meth:`response`)."""
        A, B, C, _ = self.state_space()
        s = 2j * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
        eye = np.eye(4)
        sys = s[:, None, None] * eye - A
        x = np.linalg.solve(sys, np.broadcast_to(B, (s.size, 4, 1)))
        return (C @ x)[:, 0, 0].reshape(np.shape(f))

    def response_derivative(self, f: ArrayLike, name: str) -> NDArray[np.complex128]:
        """Exact ``dG/dp`` at ``f`` [Hz] for parameter ``name`` (quotient rule on ``G(s)``)."""
        s = 2j * np.pi * np.asarray(f, dtype=float)
        ms, mus, ks, kt, c = self.ms, self.mus, self.ks, self.kt, self.c
        num, den = self.transfer_function()
        n_s, d_s = np.polyval(num, s), np.polyval(den, s)
        s2, s3, s4 = s**2, s**3, s**4
        if name == "ms":
            dn, dd = kt * s2, mus * s4 + c * s3 + (ks + kt) * s2
        elif name == "mus":
            dn, dd = 0.0 * s, ms * s4 + c * s3 + ks * s2
        elif name == "c":
            dn, dd = 0.0 * s, (ms + mus) * s3 + kt * s
        elif name == "ks":
            dn, dd = 0.0 * s, (ms + mus) * s2 + kt
        elif name == "kt":
            dn, dd = ms * s2, ms * s2 + c * s + ks
        else:
            raise ValueError(f"unknown parameter {name!r}: use one of {', '.join(PARAMETERS)}")
        return (dn * d_s - n_s * dd) / d_s**2

    def response_derivative_state_space(self, f: ArrayLike, name: str) -> NDArray[np.complex128]:
        """``dG/dp`` from the state space: ``C R dA R B + C R dB`` with ``R = (sI - A)^-1``."""
        if name not in PARAMETERS:
            raise ValueError(f"unknown parameter {name!r}: use one of {', '.join(PARAMETERS)}")
        A, B, C, _ = self.state_space()
        dA, dB = self._state_space_derivative(name)
        s = 2j * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
        sys = s[:, None, None] * np.eye(4) - A
        rb = np.linalg.solve(sys, np.broadcast_to(B, (s.size, 4, 1)))
        rdarb = np.linalg.solve(sys, dA @ rb)
        rdb = np.linalg.solve(sys, np.broadcast_to(dB, (s.size, 4, 1)))
        return (C @ (rdarb + rdb))[:, 0, 0].reshape(np.shape(f))

    def _state_space_derivative(self, name: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ms, mus, ks, kt, c = self.ms, self.mus, self.ks, self.kt, self.c
        dA = np.zeros((4, 4))
        dB = np.zeros((4, 1))
        if name == "ms":
            dA[1] = np.array([ks, c, -ks, -c]) / ms**2
        elif name == "mus":
            dA[3] = -np.array([ks, c, -(ks + kt), -c]) / mus**2
            dB[3, 0] = -kt / mus**2
        elif name == "c":
            dA[1] = np.array([0.0, -1.0, 0.0, 1.0]) / ms
            dA[3] = np.array([0.0, 1.0, 0.0, -1.0]) / mus
        elif name == "ks":
            dA[1] = np.array([-1.0, 0.0, 1.0, 0.0]) / ms
            dA[3] = np.array([1.0, 0.0, -1.0, 0.0]) / mus
        elif name == "kt":
            dA[3, 2] = -1.0 / mus
            dB[3, 0] = 1.0 / mus
        return dA, dB


@dataclass(frozen=True, eq=False)
class TabulatedResponse:
    """A frequency response received as data (for example identified from a simulation).

    Between the tabulated frequencies the magnitude is interpolated linearly in log-log
    and the unwrapped phase linearly in log f; outside them the response is NaN (the
    estimator refuses those frequencies and says so).

    Parameters
    ----------
    f : array_like
        Strictly increasing frequencies [Hz], all > 0.
    gain : array_like
        Complex response (road height to level signal) at ``f``, or its magnitude
        when ``phase`` is given or only magnitudes are known.
    phase : array_like, optional
        Phase [rad] at ``f`` (when ``gain`` holds magnitudes).
    source : str
        Where the data came from (recorded in results).
    """

    f: NDArray[np.float64]
    gain: NDArray[np.complex128]
    phase: NDArray[np.float64] | None = None
    source: str = "tabulated"
    _logmag: NDArray[np.float64] = field(init=False, repr=False)
    _phase: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        f = np.asarray(self.f, dtype=float)
        g = np.asarray(self.gain)
        if f.ndim != 1 or f.size < 2 or g.shape != f.shape:
            raise ValueError(
                f"tabulated response needs 1-D f and gain of equal length >= 2, got {f.shape} "
                f"and {g.shape}"
            )
        if not (np.all(f > 0) and np.all(np.diff(f) > 0)):
            raise ValueError("tabulated frequencies must be positive and strictly increasing [Hz]")
        if self.phase is not None:
            g = np.abs(g) * np.exp(1j * np.asarray(self.phase, dtype=float))
        g = g.astype(complex)
        if not np.all(np.isfinite(g)) or np.any(g == 0):
            raise ValueError("tabulated gain must be finite and non-zero at every frequency")
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "_logmag", np.log(np.abs(g)))
        object.__setattr__(self, "_phase", np.unwrap(np.angle(g)))

    @classmethod
    def from_model(
        cls, model: FrequencyResponse, f: ArrayLike, source: str = ""
    ) -> TabulatedResponse:
        """Tabulate another model at ``f`` [Hz]."""
        f = np.asarray(f, dtype=float)
        return cls(f, model.response(f), source=source or f"tabulated {type(model).__name__}")

    def response(self, f: ArrayLike) -> NDArray[np.complex128]:
        """Interpolated complex response at ``f`` [Hz]; NaN outside the tabulated range."""
        f = np.asarray(f, dtype=float)
        inside = (f >= self.f[0]) & (f <= self.f[-1])
        lf = np.log(np.where(inside, f, self.f[0]))
        lt = np.log(self.f)
        mag = np.exp(np.interp(lf, lt, self._logmag))
        ph = np.interp(lf, lt, self._phase)
        return np.where(inside, mag * np.exp(1j * ph), np.nan + 0j)
