"""Tune the rule baselines on the frozen v1 validation routes (grid search, never on test).

:data:`GRIDS` holds a small grid of thresholds per rule; :func:`tune` drives every
point on the validation routes and keeps the one with the highest mean return.
:data:`TUNED` records the result of the shipped run (``truckroad env tune``), so the
evaluation can use it without re-tuning; :func:`tuned_params` returns it.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from truckroad_sim.env.baselines import make_baseline
from truckroad_sim.env.evaluate import route_names, run_policy
from truckroad_sim.env.vector import RideHeightVectorEnv

__all__ = ["GRIDS", "TUNED", "tune", "tuned_params"]


def _grid(**axes: Sequence[Any]) -> list[dict[str, Any]]:
    keys = list(axes)
    return [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*axes.values())]


#: Threshold grids per rule (speeds in km/h, roughness in mm of band-passed level RMS).
GRIDS: dict[str, list[dict[str, Any]]] = {
    "speed_rule": [
        {"lower_above": a, "raise_below": a - 10.0, "dwell": 10.0, "lower_level": lv}
        for a in (65.0, 80.0)
        for lv in (-0.040, -0.025)
    ],
    "speed_rule_inhibited": [
        {
            "anchors": tuple((p, t * f) for p, t in ((1.0, 4.5), (4.0, 9.0), (7.4, 10.5))),
            "lower_above": 70.0,
            "raise_below": 60.0,
        }
        for f in (0.5, 0.8, 1.2)
    ],
    "level_roughness_rule": _grid(smooth=(1.5, 3.0), rough=(6.0, 12.0)),
}

#: Result of ``truckroad env tune`` (first 8 v1 validation routes, seed 0, default v1
#: weights; measured 2026-12-15): mean return per route -17.29 (speed rule), -18.87
#: (inhibited speed rule), -21.18 (level roughness rule).
TUNED: dict[str, dict[str, Any]] = {
    "speed_rule": {"lower_above": 80.0, "raise_below": 70.0, "dwell": 10.0, "lower_level": -0.025},
    "speed_rule_inhibited": {
        "anchors": ((1.0, 2.25), (4.0, 4.5), (7.4, 5.25)),
        "lower_above": 70.0,
        "raise_below": 60.0,
    },
    "level_roughness_rule": {"smooth": 1.5, "rough": 12.0},
}


def tuned_params(name: str) -> dict[str, Any]:
    """Tuned thresholds of baseline ``name`` (empty: its defaults)."""
    return dict(TUNED.get(name, {}))


def tune(
    names: Sequence[str] = tuple(GRIDS),
    routes: Sequence[str] | None = None,
    *,
    seed: int = 0,
    nthread: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """Grid-search each rule on ``routes`` (default: the v1 validation set).

    Returns ``{name: {"best": params, "return": mean, "grid": [(params, mean), ...]}}``.
    """
    routes = tuple(routes) if routes is not None else route_names("v1-validation")
    env_kwargs = {"version": "v1", **env_kwargs}
    probe = RideHeightVectorEnv(1, nthread=1, **env_kwargs)
    out: dict[str, Any] = {}
    for name in names:
        if name not in GRIDS:
            raise KeyError(f"no grid for {name!r}; grids: {', '.join(GRIDS)}")
        scores = []
        for j, params in enumerate(GRIDS[name]):
            pol = make_baseline(name, probe, **params)
            cb = None
            if progress is not None:
                label = f"tune {name} {j + 1}/{len(GRIDS[name])}"
                cb = lambda d, t, label=label: progress(label, d, t)  # noqa: E731
            res = run_policy(
                pol, routes, seed, name=name, nthread=nthread, progress=cb, **env_kwargs
            )
            scores.append((params, float(np.mean([r.reward for r in res]))))
        best = max(scores, key=lambda s: s[1])
        out[name] = {"best": best[0], "return": best[1], "grid": scores}
    probe.close()
    return out
