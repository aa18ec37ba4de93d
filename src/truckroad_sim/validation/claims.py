"""The claims T1-T8 drawn from Lundström (2009), judged on sweep results.

The claims paraphrase the conclusions of J. Lundström, *Road roughness estimation using
available vehicle sensors*, LiTH-ISY-EX--09/4227--SE, Linköping University 2009 (see
``docs/estimator.md``). Each judge takes a results
:class:`~truckroad_sim.validation.results.Table` and returns a :class:`Verdict`:
``confirmed``, ``refuted``, ``partly`` or ``not tested`` (the table lacks the cases or
the columns the claim needs: insufficient data), with the numbers behind it. The
thresholds are stated in each judge's docstring and in the verdict text.

A Method 1 class counts as right only if it is the true class *and* the estimate is not
merely clamped into an open-ended class: an estimate more than a factor 2 (3 dB) below
the driven road and below class A's nominal lower limit reads "A" only because A has no
lower limit in ISO 8608 (likewise above H); it counts as wrong (:func:`right`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from truckroad_sim.road.iso8608 import CLASS_NAMES
from truckroad_sim.validation.results import Table

__all__ = ["CLAIMS", "Verdict", "judge", "judge_all", "right"]

CLAIMS = {
    "T1": "With a faithful level signal and a matched model, Method 1 recovers the ISO class.",
    "T2": "The estimate is valid only in a band (about 0.02-1 cycles/m); outside it, it deviates.",
    "T3": "Sections shorter than about 500 m give unstable estimates.",
    "T4": "10 Hz and 0.1 mm resolution suffice for Method 1 if no extra ECU filtering is present.",
    "T5": "An ECU low-pass around 0.2 Hz breaks Method 1.",
    "T6": "Method 2 still ranks roads correctly on the ECU signal.",
    "T7": "Chapter 6: 10 % parameter errors give about 40 % (ks, low frequency) and 20 % "
    "(near the body resonance) error in the road PSD.",
    "T8": "The linear model misses the asymmetric damper, yet the PSD estimate is good enough "
    "in its band.",
}


@dataclass(frozen=True)
class Verdict:
    """A judged claim."""

    claim: str
    status: str
    text: str

    @property
    def statement(self) -> str:
        """The claim itself."""
        return CLAIMS[self.claim]


def _ok(t: Table) -> Table:
    if "failed" in t.columns:
        return t.where(~np.asarray(t["failed"], dtype=bool))
    return t


def _col(t: Table, name: str) -> np.ndarray:
    return t[name] if name in t.columns else np.array([None] * len(t))


def _str(t: Table, name: str) -> np.ndarray:
    return np.array(["" if v is None else str(v) for v in _col(t, name)])


def _num(t: Table, name: str) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in _col(t, name)])


def right(t: Table, truth: str = "true_class") -> np.ndarray:
    """Per row: Method 1's class is the ``truth`` class and the estimate is not clamped.

    Clamped: the estimate is class A but below A's nominal lower limit (half its mean
    Gd(n0)) and more than 3 dB under the driven road (``m1_error_db < -3``), or class H
    above H's nominal upper limit and more than 3 dB over it. Such an estimate names the
    class only because the table's end classes are open.
    """
    from truckroad_sim.road.iso8608 import road_class

    est, true = _str(t, "m1_class"), _str(t, truth)
    gd, err = _num(t, "m1_gd_n0"), _num(t, "m1_error_db")
    a, h = road_class("A"), road_class("H")
    with np.errstate(invalid="ignore"):
        floor = (est == "A") & (gd < a.nominal_lower) & (err < -3.0)
        ceiling = (est == "H") & (gd > h.nominal_upper) & (err > 3.0)
    return (est == true) & ~floor & ~ceiling


def _clamped(t: Table) -> int:
    est, true = _str(t, "m1_class"), _str(t, "true_class")
    return int(np.sum((est == true) & ~right(t)))


def _accuracy(t: Table) -> tuple[float, int]:
    return (float(np.mean(right(t))) if len(t) else math.nan), len(t)


def _spread(values: np.ndarray) -> str:
    """Mean with its spread over seeds: ``+8.9 % (sd 0.1, +8.8 to +9.0, n = 3)``."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return "n/a"
    if v.size == 1:
        return f"{v[0]:+.1f} % (n = 1)"
    return (
        f"{np.mean(v):+.1f} % (sd {np.std(v, ddof=1):.1f}, {np.min(v):+.1f} to "
        f"{np.max(v):+.1f}, n = {v.size})"
    )


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import spearmanr

    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return math.nan
    return float(spearmanr(a[ok], b[ok]).statistic)


def t1(t: Table) -> Verdict:
    """Accuracy of Method 1 on analog/decimated signals with a matched model, all classes.

    Matched: the truck's own rear-corner quarter-car (``corner``, the oracle), a response
    identified from another drive of the same truck (``identified``) or the declared
    data-sheet prior of the same truck with its load from the bus (``prior``), without
    deliberate parameter errors; the table 3.1 model whatever the truck
    (``thesis_table``) is not. Confirmed if >= 80 % of cases give the true class,
    partly if >= 50 %.
    """
    chain, model = _str(t, "level_chain"), _str(t, "model")
    errs = _str(t, "model_errors")
    matched = ["corner", "identified", "prior"]
    sel = np.isin(chain, ["analog", "decimated"]) & np.isin(model, matched)
    sel &= errs == "{}"
    sub = t.where(sel)
    if len(sub) == 0:
        return Verdict("T1", "not tested", "no faithful-signal, matched-model cases")
    acc, n = _accuracy(sub)
    err = _num(sub, "m1_error_db")
    classes = "".join(c for c in CLASS_NAMES if c in set(_str(sub, "true_class")))
    status = "confirmed" if acc >= 0.8 else "partly" if acc >= 0.5 else "refuted"
    return Verdict(
        "T1",
        status,
        f"{100 * acc:.0f} % of {n} cases (classes {classes}; model "
        f"{', '.join(sorted(set(_str(sub, 'model'))))}) classified as the true class; "
        "Gd(n0) error against the same bands on the driven road "
        f"{np.nanmean(err):+.2f} dB mean, {np.nanstd(err):.2f} dB spread, "
        f"max |error| {np.nanmax(np.abs(err)):.2f} dB (threshold: 80 %)",
    )


def t2(t: Table) -> Verdict:
    """Per third-octave error of the estimated road PSD on faithful signals.

    The valid band is where the mean |error| is below 1.5 dB. Confirmed if it spans
    roughly 0.02-1 cycles/m (its edges within a factor 2 of 0.02 and 1) and errors grow
    outside it.
    """
    chain = _str(t, "level_chain")
    sub = t.where(np.isin(chain, ["analog", "decimated"]))
    if len(sub) == 0 or "m1_band_error_db" not in sub.columns:
        return Verdict("T2", "not tested", "no faithful-signal cases with band errors")
    per: dict[float, list[float]] = {}
    for s in _str(sub, "m1_band_error_db"):
        for k, v in (json.loads(s) if s else {}).items():
            per.setdefault(float(k), []).append(v)
    if not per:
        return Verdict("T2", "not tested", "no band errors recorded")
    centres = np.array(sorted(per))
    mean_abs = np.array([np.mean(np.abs(per[c])) for c in centres])
    good = centres[mean_abs < 1.5]
    if good.size == 0:
        return Verdict("T2", "refuted", "no band is within 1.5 dB on average")
    lo, hi = float(good.min()), float(good.max())
    outside = mean_abs[(centres < lo) | (centres > hi)]
    grows = outside.size > 0 and float(np.max(outside)) > 3.0
    near = 0.01 <= lo <= 0.04 and 0.5 <= hi <= 2.0
    status = "confirmed" if near and grows else "partly" if (near or grows) else "refuted"
    worst = f", up to {np.max(outside):.1f} dB outside" if outside.size else ""
    return Verdict(
        "T2",
        status,
        f"mean |error| < 1.5 dB from {lo:.3g} to {hi:.3g} cycles/m over {len(sub)} "
        f"cases{worst} (claim: about 0.02-1 cycles/m)",
    )


def t3(t: Table) -> Verdict:
    """Spread of the Gd(n0) error against the class mean, by analysed distance.

    The error is taken against the mean Gd(n0) of the requested class
    (``m1_error_class_db``), not against the driven road: the claim is about how far a
    short section's own roughness strays from its class. The spread at a distance is the
    standard deviation over seeds; short (< 500 m) and long (>= 500 m) sections are
    compared by the root mean square of their distances' spreads. Confirmed if the short
    sections' spread exceeds 1.5 x the long ones', partly above 1.1 x, refuted otherwise;
    the spread against the driven road is listed beside it.
    """
    d = _num(t, "distance")
    dists = np.unique(np.round(d[np.isfinite(d)], -1))
    if dists.size < 2:
        return Verdict("T3", "not tested", "no distance variation in the results")
    if "m1_error_class_db" not in t.columns or not np.isfinite(_num(t, "m1_error_class_db")).any():
        return Verdict(
            "T3",
            "not tested",
            "the rows lack the error against the class mean (m1_error_class_db); rerun the "
            "study with this version",
        )
    err, road = _num(t, "m1_error_class_db"), _num(t, "m1_error_db")
    per: dict[float, tuple[float, float, int]] = {}
    for dist in dists:
        sel = (np.round(d, -1) == dist) & np.isfinite(err)
        if sel.sum() >= 2:
            per[float(dist)] = (
                float(np.std(err[sel])),
                float(np.nanstd(road[sel])),
                int(sel.sum()),
            )
    short = [s for k, (s, _, _) in per.items() if k < 490]
    long = [s for k, (s, _, _) in per.items() if k >= 490]
    if not short or not long:
        return Verdict(
            "T3", "not tested", "need two or more seeds at distances both under and over 500 m"
        )
    s_short, s_long = (
        float(np.sqrt(np.mean(np.square(short)))),
        float(np.sqrt(np.mean(np.square(long)))),
    )
    ratio = s_short / s_long if s_long > 0 else math.inf
    by_d = "; ".join(
        f"{k:.0f} m: {s:.2f} dB (driven road {r:.2f} dB)" for k, (s, r, _) in per.items()
    )
    n = max(v[2] for v in per.values())
    status = "confirmed" if ratio > 1.5 else "partly" if ratio > 1.1 else "refuted"
    return Verdict(
        "T3",
        status,
        f"spread of the error against the class mean over {n} seeds: {s_short:.2f} dB under "
        f"500 m vs {s_long:.2f} dB from 500 m (ratio {ratio:.2f}, threshold 1.5); by "
        f"distance: {by_d}",
    )


def _paired(t: Table, a_sel: np.ndarray, b_sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Method 1 errors of two chains matched by (seed index, requested class, speed)."""
    keys = list(
        zip(
            _num(t, "seed_index"),
            _str(t, "requested_class"),
            np.round(_num(t, "speed"), 3),
            strict=True,
        )
    )
    err = _num(t, "m1_error_db")
    a = {k: e for k, e, s in zip(keys, err, a_sel, strict=True) if s}
    b = {k: e for k, e, s in zip(keys, err, b_sel, strict=True) if s}
    common = sorted(set(a) & set(b))
    return np.array([a[k] for k in common]), np.array([b[k] for k in common])


def t4(t: Table) -> Verdict:
    """10 Hz / 0.1 mm signals without ECU filtering.

    With analog cases on the same roads: confirmed if the decimated 10 Hz / 0.1 mm
    estimates differ from the analog ones by < 0.5 dB on average and classify as well
    (accuracy within 10 points). Otherwise, on unfiltered 10 Hz / 0.1 mm ECU cases:
    confirmed if >= 80 % are right with mean |error| < 1 dB against the driven road.
    """
    chain, fs = _str(t, "level_chain"), _num(t, "fs")
    res, cutoff = _num(t, "resolution"), _num(t, "ecu_cutoff")
    analog = chain == "analog"
    low = (chain == "decimated") & (np.abs(fs - 10.0) < 1e-6)
    a, b = _paired(t, analog, low)
    if a.size:
        diff = np.nanmean(np.abs(b - a))
        acc_a, _ = _accuracy(t.where(analog))
        acc_b, _ = _accuracy(t.where(low))
        status = (
            "confirmed"
            if diff < 0.5 and acc_b >= acc_a - 0.1
            else "partly"
            if diff < 1.5
            else "refuted"
        )
        return Verdict(
            "T4",
            status,
            f"10 Hz / 0.1 mm vs analog 500 Hz: mean |difference| {diff:.2f} dB over "
            f"{a.size} paired cases; accuracy {100 * acc_b:.0f} % vs "
            f"{100 * acc_a:.0f} % (threshold 0.5 dB)",
        )
    spec = (
        (chain == "spec") & (np.abs(fs - 10.0) < 1e-6) & (np.abs(res - 1e-4) < 1e-9) & ~(cutoff > 0)
    )
    if not spec.any():
        return Verdict("T4", "not tested", "no 10 Hz / 0.1 mm cases")
    sub = t.where(spec)
    acc, n = _accuracy(sub)
    err = np.nanmean(np.abs(_num(sub, "m1_error_db")))
    others = []
    for r in sorted(set(np.round(res[chain == "spec"], 6))):
        for f in sorted(set(np.round(fs[chain == "spec"], 3))):
            sel = (chain == "spec") & (np.round(res, 6) == r) & (np.round(fs, 3) == f)
            if sel.any():
                e = np.nanmean(np.abs(_num(t.where(sel), "m1_error_db")))
                others.append(f"{1e3 * r:g} mm @ {f:g} Hz: {e:.2f} dB")
    status = "confirmed" if acc >= 0.8 and err < 1.0 else "partly" if acc >= 0.5 else "refuted"
    return Verdict(
        "T4",
        status,
        f"unfiltered 10 Hz / 0.1 mm ECU signal: {100 * acc:.0f} % of {n} right, "
        f"mean |error| {err:.2f} dB (threshold 80 %, 1 dB); mean |error| by "
        f"resolution and rate: {'; '.join(others)}",
    )


def t5(t: Table) -> Verdict:
    """Method 1 on signals behind an undeclared ECU low-pass of 0.3 Hz or less (the
    thesis-observed chain has 0.2 Hz). Confirmed ("breaks") if accuracy < 50 % or the mean
    |error| exceeds 3 dB; refuted otherwise. An estimate clamped at the class-A floor
    counts as wrong (see :func:`right`). Errors by cut-off are listed when the sweep
    varies it."""
    cutoff = _num(t, "ecu_cutoff")
    sel = (cutoff > 0) & (cutoff <= 0.3)
    sub = t.where(sel)
    if len(sub) == 0:
        return Verdict("T5", "not tested", "no cases behind a <= 0.3 Hz ECU low-pass")
    acc, n = _accuracy(sub)
    err = _num(sub, "m1_error_db")
    invalid = float(np.mean(~np.asarray(_col(sub, "m1_valid"), dtype=bool)))
    broken = acc < 0.5 or np.nanmean(np.abs(err)) > 3.0
    by_cut = []
    for c in sorted(set(np.round(cutoff, 4))):
        part = t.where(np.round(cutoff, 4) == c)
        a, _ = _accuracy(part)
        e = np.nanmean(np.abs(_num(part, "m1_error_db")))
        by_cut.append(f"{'none' if c == 0 else f'{c:g} Hz'}: {100 * a:.0f} % right, {e:.1f} dB")
    clamped = _clamped(sub)
    floor = (
        f" ({clamped} more named the true class A only at the class-A floor, counted wrong)"
        if clamped
        else ""
    )
    text = (
        f"behind a <= 0.3 Hz ECU low-pass: {100 * acc:.0f} % of {n} cases right{floor}, mean "
        f"|error| {np.nanmean(np.abs(err)):.1f} dB, {100 * invalid:.0f} % flagged invalid by "
        "the estimator's own checks (breaks if accuracy < 50 % or |error| > 3 dB)"
    )
    if len(by_cut) > 1:
        text += "; by cut-off: " + "; ".join(by_cut)
    return Verdict("T5", "confirmed" if broken else "refuted", text)


def t6(t: Table) -> Verdict:
    """Spearman rank correlation of the Method 2 index with the true Gd(n0) on ECU signals,
    per chain and speed. Confirmed if every correlation is >= 0.9, partly if >= 0.7."""
    sel = np.isin(_str(t, "level_chain"), ["thesis_observed", "spec"])
    sub = t.where(sel)
    if len(sub) < 3:
        return Verdict("T6", "not tested", "no ECU-signal cases")
    speeds = np.round(_num(sub, "speed"), 3)
    chains = _str(sub, "level_chain")
    rhos = []
    # per chain and speed: the index is uncompensated, so only like is ranked with like
    for chain in sorted(set(chains)):
        for v in np.unique(speeds):
            part = sub.where((speeds == v) & (chains == chain))
            if len(set(_str(part, "true_class"))) >= 3:  # a ranking needs several classes
                rho = _spearman(_num(part, "m2_rms"), _num(part, "true_gd_n0"))
                rhos.append((f"{chain} {v:g} m/s", rho))
    if not rhos:
        return Verdict("T6", "not tested", "no speed with three or more true classes")
    worst = min(r for _, r in rhos)
    status = "confirmed" if worst >= 0.9 else "partly" if worst >= 0.7 else "refuted"
    text = ", ".join(f"{v}: {r:.2f}" for v, r in rhos)
    return Verdict(
        "T6",
        status,
        f"rank correlation of the Method 2 index with the true "
        f"Gd(n0) on the ECU signal: {text} (threshold 0.9)",
    )


def _model(errors: dict[str, float]):
    from truckroad_sim.estimator import QuarterCar

    true = QuarterCar()
    wrong = true.with_(
        **{
            k.removesuffix("_error"): getattr(true, k.removesuffix("_error")) * (1 + v)
            for k, v in errors.items()
            if k != "speed_error"
        }
    )
    return true, wrong


def _predicted_ratio(errors: dict[str, float], speed: float) -> float:
    """Exact analytic effect of model errors on the w = 2 fit over the thesis band.

    The estimate is ``v Phi_Y / |G_model|^2`` while the data follow ``G_true``, so each
    third-octave is off by ``|G_true|^2 / |G_model|^2``; the fit averages the log over the
    bands of 0.02 .. 1/(2 pi) cycles/m at the case's speed.
    """
    from truckroad_sim.road.iso8608 import frequency_bands

    true, wrong = _model(errors)
    centres = frequency_bands(3, 0.02, 1 / (2 * np.pi)).centres * speed
    g_t, g_w = np.abs(true.response(centres)), np.abs(wrong.response(centres))
    ratio = float(np.exp(np.mean(np.log(g_t**2 / g_w**2))))
    if "speed_error" in errors:  # Phi = v Phi_Y(f) at n = f / v: w = 2 gives (1 + e)^-1
        ratio /= 1 + errors["speed_error"]
    return ratio


def _predicted_at(errors: dict[str, float], f: float) -> float:
    """Exact relative change ``|G_true|^2 / |G_model|^2 - 1`` of the estimate at ``f`` [Hz]."""
    true, wrong = _model(errors)
    ff = np.array([f])
    return float(np.abs(true.response(ff))[0] ** 2 / np.abs(wrong.response(ff))[0] ** 2 - 1)


def _band_pairs(t: Table, a_sel: np.ndarray, b_sel: np.ndarray) -> tuple[float, np.ndarray]:
    """The lowest third-octave centre [cycles/m] both chains resolve on every paired drive
    and the per-drive relative change of the estimate there (b over a)."""
    keys = list(zip(_num(t, "seed_index"), _str(t, "requested_class"), strict=True))
    bands = [json.loads(s) if s else {} for s in _str(t, "m1_band_error_db")]
    a = {k: b for k, b, s in zip(keys, bands, a_sel, strict=True) if s}
    b = {k: v for k, v, s in zip(keys, bands, b_sel, strict=True) if s}
    common = sorted(set(a) & set(b))
    shared = [set(a[k]) & set(b[k]) for k in common]
    if not shared or not set.intersection(*shared):
        return math.nan, np.array([])
    lowest = min(set.intersection(*shared), key=float)
    return float(lowest), np.array(
        [100 * (10 ** ((b[k][lowest] - a[k][lowest]) / 10) - 1) for k in common]
    )


def t7(t: Table) -> Verdict:
    """10 % model errors: the low-frequency sensitivity against the thesis's 40 % (ks),
    and separately the effect on the fitted Gd(n0).

    The thesis's 40 % is a low-frequency sensitivity of the estimated road PSD. It is
    measured here where the sweep's spectra reach lowest: the lowest third-octave band
    every paired drive resolves (the same drive estimated with the matched and the
    wrong model, so the road cancels), with the exact model's prediction at that band
    and in the limit f -> 0. Confirmed if the simulated low-frequency ks effect exceeds
    30 %, refuted if it stays below (and near the exact prediction), partly if there is
    no ks case. The effect on the fitted Gd(n0) of every error set is reported apart,
    as mean, spread and range over seeds next to the exact prediction for the w = 2 fit.
    """
    errs = _str(t, "model_errors")
    base = errs == "{}"
    if not base.any() or base.all():
        return Verdict("T7", "not tested", "need matched and 10 %-error cases")
    lines, low_text, ks_low = [], "", None
    speed = float(np.nanmean(_num(t, "speed")))
    for e in sorted(set(errs[~base])):
        a, b = _paired(t, base, errs == e)
        if not a.size:
            continue
        errors = json.loads(e)
        sim = 100 * (10 ** ((b - a) / 10) - 1)
        pred = 100 * (_predicted_ratio(errors, speed) - 1)
        name = ", ".join(f"{k.removesuffix('_error')} {100 * v:+g} %" for k, v in errors.items())
        lines.append(f"{name}: {_spread(sim)}, exact {pred:+.1f} %")
        if set(errors) == {"ks_error"}:
            n_low, low = _band_pairs(t, base, errs == e)
            if low.size:
                ks_low = float(np.mean(low))
                f_low = n_low * speed
                low_text = (
                    f"low-frequency effect of ks {100 * errors['ks_error']:+g} % on the road PSD "
                    f"(lowest band {n_low:.3g} cycles/m = {f_low:.2g} Hz at {speed:g} m/s): "
                    f"simulated {_spread(low)}, exact {100 * _predicted_at(errors, f_low):+.1f} "
                    f"% there and {100 * _predicted_at(errors, 1e-4):+.1f} % as f -> 0; thesis "
                    "about 40 %. "
                )
    if not lines:
        return Verdict("T7", "not tested", "no matched and 10 %-error cases on the same drives")
    text = (
        f"{low_text}Effect on the fitted Gd(n0) (w = 2, 0.02-0.16 cycles/m), mean over "
        f"seeds: {'; '.join(lines)}"
    )
    status = "partly" if ks_low is None else "confirmed" if abs(ks_low) > 30 else "refuted"
    return Verdict("T7", status, text)


def _asymmetric(scenario_json: str) -> bool:
    v = json.loads(scenario_json).get("vehicle", {}) if scenario_json else {}
    reb, comp = v.get("damper_rear_rebound"), v.get("damper_rear_compression")
    return reb is not None and comp is not None and abs(reb - comp) > 1e-6 * max(reb, comp)


def t8(t: Table) -> Verdict:
    """Asymmetric vs linear rear damper (same mean damping), both estimated with the linear
    model. Confirmed if the asymmetric truck's mean |error| stays below 1.5 dB ("good
    enough in its band") while it differs measurably (> 0.2 dB) from the linear truck.
    """
    if "damper_rear_rebound" in t.columns:  # a study summary carries the two columns
        reb, comp = _num(t, "damper_rear_rebound"), _num(t, "damper_rear_compression")
        with np.errstate(invalid="ignore"):
            asym = np.abs(reb - comp) > 1e-6 * np.fmax(reb, comp)
    else:
        asym = np.array([_asymmetric(s) for s in _str(t, "scenario_json")])
    if not asym.any() or asym.all():
        return Verdict("T8", "not tested", "need asymmetric and linear damper cases")
    a, b = _paired(t, ~asym, asym)
    if a.size == 0:
        return Verdict("T8", "not tested", "no paired cases")
    mean_lin, mean_asym = np.nanmean(np.abs(a)), np.nanmean(np.abs(b))
    shift = np.nanmean(b - a)
    status = (
        "confirmed"
        if mean_asym < 1.5 and abs(shift) > 0.2
        else "partly"
        if mean_asym < 1.5
        else "refuted"
    )
    return Verdict(
        "T8",
        status,
        f"linear damper: mean |error| {mean_lin:.2f} dB; asymmetric damper: {mean_asym:.2f} dB "
        f"(shift {shift:+.2f} dB) over {a.size} paired cases (good enough if < 1.5 dB)",
    )


_JUDGES: dict[str, Callable[[Table], Verdict]] = {
    "T1": t1,
    "T2": t2,
    "T3": t3,
    "T4": t4,
    "T5": t5,
    "T6": t6,
    "T7": t7,
    "T8": t8,
}


def judge(claim: str, table: Table) -> Verdict:
    """Judge one claim on a results table (failed cases left out)."""
    return _JUDGES[claim](_ok(table))


def judge_all(table: Table, claims: tuple[str, ...] | list[str] = tuple(_JUDGES)) -> list[Verdict]:
    """Judge several claims."""
    return [judge(c, table) for c in claims]
