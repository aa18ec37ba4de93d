"""Sweep reports: confusion matrices, errors against the swept parameters, Method 2 against
class, the thesis claims; PNG files and one self-contained HTML page (images inlined)."""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np

from truckroad_sim.figures import figure_bytes
from truckroad_sim.io import atomic_write_bytes, atomic_write_text
from truckroad_sim.road.iso8608 import CLASS_NAMES
from truckroad_sim.validation.claims import judge_all, right
from truckroad_sim.validation.results import Table, load_results, read_manifest

__all__ = ["confusion", "headlines", "write_report"]


def confusion(table: Table, est: str = "m1_class", true: str = "true_class"):
    """Confusion matrix of estimated vs true class.

    Returns
    -------
    labels : list of str
        Class letters present (plus "-" for no estimate).
    counts : ndarray of int, shape (len(labels), len(labels))
        Rows true class, columns estimated class.
    """
    t = [str(v) for v in table[true]]
    e = [str(v) if v else "-" for v in table[est]]
    present = [c for c in CLASS_NAMES if c in set(t) | set(e)]
    labels = present + (["-"] if "-" in e else [])
    idx = {c: i for i, c in enumerate(labels)}
    counts = np.zeros((len(labels), len(labels)), dtype=int)
    for a, b in zip(t, e, strict=True):
        if a in idx:
            counts[idx[a], idx[b]] += 1
    return labels, counts


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    try:
        return figure_bytes(fig, "png", dpi=110)
    finally:
        plt.close(fig)


def _plot_confusion(table: Table, est: str, title: str) -> bytes:
    import matplotlib.pyplot as plt

    labels, counts = confusion(table, est)
    fig, ax = plt.subplots(figsize=(4.2, 3.8), layout="constrained")
    ax.imshow(counts, cmap="Blues")
    for i in range(len(labels)):
        for j in range(len(labels)):
            if counts[i, j]:
                ax.text(
                    j,
                    i,
                    str(counts[i, j]),
                    ha="center",
                    va="center",
                    color="white" if counts[i, j] > counts.max() / 2 else "black",
                )
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("estimated class")
    ax.set_ylabel("true class (ISO 8608, driven road)")
    acc = np.trace(counts) / max(counts.sum(), 1)
    ax.set_title(f"{title}: {100 * acc:.0f} % right")
    return _png(fig)


_UNITS = {
    "drive.speed": "speed [m/s]",
    "speed": "speed [m/s]",
    "sensors.resolution": "resolution [m]",
    "sensors.broadcast_period": "broadcast period [s]",
    "sensors.ecu_cutoff": "ECU cut-off [Hz]",
    "sensors.decimate_to": "sample rate [Hz]",
    "estimator.distance": "distance [m]",
    "vehicle.preset": "load preset",
    "sensors.level_chain": "signal chain",
    "road.segments.0.iso_class": "road class",
}


def _param_values(table: Table, key: str) -> list:
    return [json.loads(o).get(key) for o in table["overrides"]]


def _plot_error_vs(table: Table, key: str) -> bytes:
    import matplotlib.pyplot as plt

    vals = _param_values(table, key)
    err = np.array([math.nan if v is None else v for v in table["m1_error_db"]], dtype=float)
    fig, ax = plt.subplots(figsize=(5.2, 3.6), layout="constrained")
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
    if numeric:
        x = np.array(vals, dtype=float)
        ax.plot(x, err, "o", alpha=0.6)
        ux = np.unique(x)
        ax.plot(ux, [np.nanmean(err[x == u]) for u in ux], "k-", lw=1.5, label="mean")
        if ux.min() > 0 and ux.max() / ux.min() > 20:
            ax.set_xscale("log")
    else:
        cats = sorted({str(v) for v in vals})
        pos = {c: i for i, c in enumerate(cats)}
        x = np.array([pos[str(v)] for v in vals], dtype=float)
        ax.plot(x + np.random.default_rng(0).uniform(-0.08, 0.08, x.size), err, "o", alpha=0.6)
        ax.plot(
            range(len(cats)),
            [np.nanmean(err[x == i]) for i in range(len(cats))],
            "k_",
            ms=30,
            mew=2,
            label="mean",
        )
        ax.set_xticks(range(len(cats)), cats, rotation=20)
    ax.axhspan(-3.01, 3.01, color="0.9", zorder=0, label="one class (±3 dB)")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xlabel(_UNITS.get(key, key))
    ax.set_ylabel("Method 1 Gd(n0) error [dB]")
    ax.legend(fontsize=7)
    ax.grid(True, lw=0.3)
    return _png(fig)


def _plot_method2(table: Table) -> bytes:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.6), layout="constrained")
    gd = np.array(table["true_gd_n0"], dtype=float)
    m2 = np.array(table["m2_rms"], dtype=float)
    chains = [str(c) for c in table["level_chain"]]
    for chain in sorted(set(chains)):
        sel = np.array([c == chain for c in chains])
        ax.loglog(gd[sel] * 1e6, m2[sel] * 1e3, "o", alpha=0.7, label=chain)
    for c in CLASS_NAMES:
        from truckroad_sim.road.iso8608 import road_class

        g = road_class(c).gd_mean * 1e6
        if gd.size and np.nanmin(gd) * 1e6 / 2 <= g <= np.nanmax(gd) * 1e6 * 2:
            ax.axvline(g, color="0.85", lw=0.8)
            ax.text(g, ax.get_ylim()[1], c, ha="center", va="bottom", fontsize=8)
    ax.set_xlabel("true Gd(n0) [1e-6 m³]")
    ax.set_ylabel("Method 2 index (band-pass RMS) [mm]")
    ax.legend(fontsize=7)
    ax.grid(True, which="both", lw=0.3)
    return _png(fig)


def write_report(results: str | Path, out: str | Path | None = None) -> Path:
    """Write PNGs and ``report.html`` for a results folder; returns the HTML path."""
    root = Path(results)
    table = load_results(root)
    try:
        manifest = read_manifest(root)
    except FileNotFoundError:
        manifest = {}
    out_dir = Path(out) if out else root / "report"
    failed = np.array([bool(v) for v in table["failed"]]) if "failed" in table.columns else None
    ok = table.where(~failed) if failed is not None else table
    images: list[tuple[str, str, bytes]] = []
    if len(ok):
        images.append(
            (
                "confusion_method1.png",
                "Method 1 (line fit)",
                _plot_confusion(ok, "m1_class", "Method 1 line fit"),
            )
        )
        if "m1_rms_class" in ok.columns:
            images.append(
                (
                    "confusion_method1_rms.png",
                    "Method 1 (RMS in band)",
                    _plot_confusion(ok, "m1_rms_class", "Method 1 RMS"),
                )
            )
        keys = sorted({k for o in ok["overrides"] for k in json.loads(o)})
        for key in keys:
            if len({json.dumps(v) for v in _param_values(ok, key)}) > 1:
                name = "error_vs_" + key.replace(".", "_") + ".png"
                images.append((name, f"Error against {key}", _plot_error_vs(ok, key)))
        images.append(
            ("method2_vs_class.png", "Method 2 index against the true level", _plot_method2(ok))
        )
    for name, _, png in images:
        atomic_write_bytes(out_dir / name, png)
    claims = manifest.get("claims") or []
    verdicts = judge_all(ok, claims) if len(ok) and claims else []
    page = _html(manifest, table, ok, images, verdicts)
    return atomic_write_text(out_dir / "report.html", page)


def _floats(table: Table, name: str) -> np.ndarray:
    if name not in table.columns:
        return np.full(len(table), math.nan)
    return np.array([math.nan if v is None else v for v in table[name]], float)


def _mean_spread(x: np.ndarray) -> str:
    x = x[np.isfinite(x)]
    return f"{np.mean(x):+.2f} dB mean, {np.std(x):.2f} dB spread" if x.size else "n/a"


def headlines(table: Table) -> list[dict[str, str]]:
    """Headline numbers per signal chain (never pooled across chains).

    A study that runs a faithful and a deliberately broken chain side by side would
    otherwise report one average of both. Each entry: ``chain`` (level chain, "via CAN
    log" when decoded from a log), ``cases``, ``right`` (Method 1 class right, clamped
    class-A estimates counted wrong), ``right_requested`` (the same against the requested
    class), ``error_road`` and ``error_class`` (Gd(n0) error
    against the driven road's bands and against the requested class's mean), ``valid``
    (share flagged valid by the estimator).
    """
    if not len(table):
        return []
    chains = [str(c) for c in table["level_chain"]]
    can = (
        [bool(v) for v in table["can_log"]] if "can_log" in table.columns else [False] * len(chains)
    )
    labels = [c + (" via CAN log" if b else "") for c, b in zip(chains, can, strict=True)]
    out = []
    for label in sorted(set(labels)):
        part = table.where(np.array([x == label for x in labels]))
        valid = np.array([bool(v) for v in part["m1_valid"]]) if "m1_valid" in part.columns else []
        out.append(
            {
                "chain": label,
                "cases": str(len(part)),
                "right": f"{100 * np.mean(right(part)):.0f} %",
                "right_requested": f"{100 * np.mean(right(part, 'requested_class')):.0f} %",
                "error_road": _mean_spread(_floats(part, "m1_error_db")),
                "error_class": _mean_spread(_floats(part, "m1_error_class_db")),
                "valid": f"{100 * np.mean(valid):.0f} %" if len(valid) else "n/a",
            }
        )
    return out


def _html(manifest: dict, table: Table, ok: Table, images, verdicts) -> str:
    esc = html.escape
    n, n_ok = len(table), len(ok)
    heads = "".join(
        f"<tr><td>{esc(h['chain'])}</td><td>{h['cases']}</td><td>{h['right']}</td>"
        f"<td>{h['right_requested']}</td>"
        f"<td>{h['error_road']}</td><td>{h['error_class']}</td><td>{h['valid']}</td></tr>"
        for h in headlines(ok)
    )
    rows = "".join(
        f"<tr><td><b>{v.claim}</b></td><td>{esc(v.statement)}</td>"
        f"<td class='{v.status.replace(' ', '_')}'>{v.status}</td><td>{esc(v.text)}</td></tr>"
        for v in verdicts
    )
    claims = (
        (
            f"<h2>Thesis claims</h2><table><tr><th></th><th>claim</th><th>verdict</th>"
            f"<th>numbers</th></tr>{rows}</table>"
        )
        if verdicts
        else ""
    )
    figs = "".join(
        f"<figure><img src='data:image/png;base64,{base64.b64encode(png).decode()}' "
        f"alt='{esc(title)}'><figcaption>{esc(title)}</figcaption></figure>"
        for _, title, png in images
    )
    grid = esc(
        json.dumps(
            {
                "grid": manifest.get("grid"),
                "zip": manifest.get("zip"),
                "seeds": manifest.get("seeds"),
            },
            indent=1,
        )
    )
    versions = ""
    if n_ok and "versions" in ok.columns:
        versions = esc(str(ok["versions"][0]))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>truckroad_sim sweep {esc(str(manifest.get("sweep", "")))}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
td, th {{ border: 1px solid #ccc; padding: 4px 8px; vertical-align: top; font-size: 14px; }}
.confirmed {{ background: #d8f0d8; }} .refuted {{ background: #f6d6d6; }}
.partly {{ background: #f8ecc8; }} .not_tested {{ background: #eee; }}
figure {{ display: inline-block; margin: 0.5em; }} img {{ max-width: 520px; }}
pre {{ background: #f6f6f6; padding: 0.6em; font-size: 12px; }}
</style></head><body>
<h1>Sweep {esc(str(manifest.get("sweep", "")))}</h1>
<p>{esc(str(manifest.get("description", "")))}</p>
<table>
<tr><td>cases</td><td>{n} ({n - n_ok} failed)</td></tr>
<tr><td>source</td><td>{esc(str(manifest.get("source", "")))}</td></tr>
<tr><td>scheduler</td><td>{esc(str(manifest.get("scheduler", "")))}</td></tr>
<tr><td>versions</td><td>{versions}</td></tr>
</table>
<h2>Method 1 per signal chain</h2>
<table><tr><th>signal chain</th><th>cases</th><th>class right (driven road)</th>
<th>class right (requested class)</th>
<th>Gd(n0) error against the driven road (same bands)</th>
<th>Gd(n0) error against the class mean</th><th>flagged valid</th></tr>{heads}</table>
{claims}
<h2>Figures</h2>
{figs}
<h2>Sweep definition</h2>
<pre>{grid}</pre>
</body></html>
"""
