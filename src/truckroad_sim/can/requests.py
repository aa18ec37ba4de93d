"""Level requests on the bus (ASC2, ASC6), consumed by the truck model.

A body controller (or a test bench, or a ride-height policy) asks the suspension ECU for
a level with ASC2 (nominal level request: NL1, NL2, NL3, preset) and ASC6 (the preset
level per corner, mm above normal level 1). :func:`encode_level_requests` puts a level
schedule on the bus; :func:`level_schedule` turns decoded frames back into the schedule
``[(t [s], level), ...]`` that :func:`truckroad_sim.sim.simulate` takes as ``level``.
"""

from __future__ import annotations

import math

import numpy as np

from truckroad_sim.can.codec import decode
from truckroad_sim.can.dbc import load_database, pack
from truckroad_sim.can.frames import Frames

__all__ = ["encode_level_requests", "level_schedule"]

_CODES = {"normal": 1, "NL1": 1, "NL2": 2, "NL3": 3}
_NAMES = {1: "normal", 2: "NL2", 3: "NL3"}


def _code(level: str | float) -> tuple[int, float]:
    """ASC2 request code and ASC6 preset [mm] (NaN when not a preset) of a level."""
    if isinstance(level, str) and level in _CODES:
        return _CODES[level], math.nan
    if isinstance(level, str) and level.strip().endswith("mm"):
        return 4, float(level.strip()[:-2])
    if isinstance(level, int | float):
        return 4, 1e3 * float(level)
    raise ValueError(f"level {level!r}: use normal, NL2, NL3, '<n> mm' or metres")


def encode_level_requests(
    schedule: list[tuple[float, str | float]],
    t_end: float,
    period: float = 0.1,
    *,
    jitter: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Frames:
    """ASC2 (and, for presets, ASC6) frames repeating a level schedule every ``period``.

    Parameters
    ----------
    schedule : list of (float, str or float)
        ``(time [s], level)`` pairs, time-ordered; a level is ``"normal"``, ``"NL2"``,
        ``"NL3"``, ``"<n> mm"`` or metres above normal level 1.
    t_end : float
        End of the frames [s].
    period : float
        Repetition period of the requests [s] (J1939: 100 ms while active).
    jitter : float
        Timing jitter [s]: each request is offset uniformly in ``[-jitter, +jitter]``
        (below half the period); needs ``rng``. The level each request asks for is that of
        its nominal time.
    rng : numpy.random.Generator, optional
        Source of the jitter (the same seed gives the same time stamps to the bit).
    """
    if not schedule:
        raise ValueError("empty level schedule")
    if not 0 <= jitter < 0.5 * period:
        raise ValueError(f"jitter {jitter!r} s must be in [0, period/2 = {0.5 * period:g} s)")
    if jitter and rng is None:
        raise ValueError("jitter needs a random generator: pass rng=np.random.default_rng(seed)")
    db = load_database()
    nominal = np.arange(schedule[0][0], t_end, period)
    t = nominal + rng.uniform(-jitter, jitter, nominal.size) if jitter else nominal
    starts = np.array([s[0] for s in schedule])
    idx = np.searchsorted(starts, nominal + 1e-9, side="right") - 1
    codes = np.array([_code(s[1]) for s in schedule])
    rear_code, preset_mm = codes[idx, 0], codes[idx, 1]
    asc2, _ = pack("ASC2", {"NominalLevelRequestRearAxle": rear_code}, t.size)
    parts = [(t, np.full(t.size, db.get_message_by_name("ASC2").frame_id, np.uint32), asc2)]
    has_preset = np.isfinite(preset_mm)
    if has_preset.any():
        tp = t[has_preset] + 0.001  # ASC6 right after the ASC2 that asks for the preset
        asc6, _ = pack(
            "ASC6",
            {
                "LevelPresetRearAxleLeft": preset_mm[has_preset],
                "LevelPresetRearAxleRight": preset_mm[has_preset],
            },
            int(has_preset.sum()),
        )
        parts.append(
            (tp, np.full(tp.size, db.get_message_by_name("ASC6").frame_id, np.uint32), asc6)
        )
    tt = np.concatenate([p[0] for p in parts])
    order = np.argsort(tt, kind="stable")
    return Frames(
        tt[order],
        np.concatenate([p[1] for p in parts])[order],
        np.concatenate([p[2] for p in parts])[order],
    )


def level_schedule(frames: Frames) -> list[tuple[float, str | float]]:
    """The level schedule the truck's ECU follows from the ASC2/ASC6 frames on the bus.

    Each change of the requested rear level becomes one ``(t [s], level)`` entry: NL codes
    as names, presets as metres (from ASC6, rear left). Requests that are not available
    or unknown keep the previous level.
    """
    log = decode(frames)
    if "ASC2.NominalLevelRequestRearAxle" not in log.signals:
        return []
    req = log["ASC2.NominalLevelRequestRearAxle"]
    preset = log.signals.get("ASC6.LevelPresetRearAxleLeft")
    out: list[tuple[float, str | float]] = []
    current: str | float | None = None
    for t, code in zip(req.t, req.value, strict=True):
        if not np.isfinite(code):
            continue
        if int(code) in _NAMES:
            level: str | float = _NAMES[int(code)]
        elif int(code) == 4 and preset is not None:
            # the ASC6 of this request: the first one at or after it, before the next request
            i = int(np.searchsorted(preset.t, t, side="left"))
            if i >= preset.t.size or preset.t[i] - t > 0.01 or not np.isfinite(preset.value[i]):
                continue
            level = float(preset.value[i]) * 1e-3
        else:
            continue
        if level != current:
            out.append((float(t), level))
            current = level
    return out
