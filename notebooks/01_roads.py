# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 · ISO 8608 roads: generate, classify, plot
#
# This notebook walks through the road stage of truckroad_sim: the ISO 8608 class table,
# generating a seeded two-track road, classifying it exactly as the standard prescribes,
# a route whose class changes along the way, a non-Gaussian (Laplace) road, localised
# potholes, and the OpenCRG export.
#
# It is kept as a jupytext percent file (open it in Jupyter with jupytext, or run it as
# a script). `TRUCKROAD_QUICK=1` makes it fast (shorter roads, fewer seeds); the test
# suite runs it that way.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

from truckroad_sim.road import (
    Coherence,
    Laplace,
    Pothole,
    RoadSpec,
    Segment,
    class_table,
    classify,
    generate,
)
from truckroad_sim.road.plot import plot_profile, plot_psd

QUICK = os.environ.get("TRUCKROAD_QUICK") == "1"
LENGTH = 1000.0 if QUICK else 5000.0  # m
SEEDS = range(3 if QUICK else 20)

# %% [markdown]
# ## The class table
# Geometric means `16 * 4**k * 1e-6` m^3 at n0 = 0.1 cycles/m, limits at half and double.

# %%
for c in class_table():
    print(
        f"{c.name}: Gd(n0) = {c.gd_mean * 1e6:8.0f}e-6 m^3   limits {c.gd_lower * 1e6:8.0f}"
        f" .. {c.gd_upper * 1e6:8.0f}e-6 m^3"
    )

# %% [markdown]
# ## One road, classified
# The default generator is an exact stationary Gaussian realisation (inverse FFT with
# random amplitudes). The classifier fits the ISO line with w = 2 over the eight octaves.

# %%
spec = RoadSpec.iso("C", LENGTH)
road = generate(spec, seed=1)
result = classify(road)
print(result.summary())
plot_psd(result)
plt.show()

# %% [markdown]
# ## Seed-to-seed spread
# A Gaussian road of finite length has a random spectrum: the fitted level of a 1 km road
# spreads by about 0.3 dB between seeds (the deterministic-amplitude method spreads less,
# which makes estimators look better than they are on real roads).

# %%
for method in ("random", "deterministic"):
    errs = [
        10
        * np.log10(classify(generate(RoadSpec.iso("C", 1000.0, method=method), s)).gd_n0 / 256e-6)
        for s in SEEDS
    ]
    print(
        f"{method:13s}: mean {np.mean(errs):+.2f} dB, std {np.std(errs):.2f} dB "
        f"over {len(errs)} seeds"
    )

# %% [markdown]
# ## A route, a pothole and two tracks
# Segments are crossfaded over 20 m so heights stay continuous; the pothole is a separate
# layer, so the base road's class stays known.

# %%
route = RoadSpec(
    segments=(Segment(LENGTH / 2, iso_class="A"), Segment(LENGTH / 2, iso_class="D")),
    coherence=Coherence("bormann"),
    events=(Pothole(position=LENGTH / 4, length=1.0, depth=0.05, track="left"),),
)
r = generate(route, seed=7)
plot_profile(r)
plt.show()
for name, part in (
    ("first half", r.slice(0, LENGTH / 2 - 10)),
    ("second half", r.slice(LENGTH / 2 + 10, LENGTH)),
):
    print(
        name,
        "->",
        classify(part, layer="base").iso_class,
        "(with events:",
        classify(part).iso_class + ")",
    )

# %% [markdown]
# ## Non-Gaussian roads
# The Laplace option (gamma-distributed variance per 20 m block) keeps the PSD but makes
# the band-passed road heavy-tailed: kurtosis about 3 (1 + nu).

# %%
from scipy import signal, stats

lap = RoadSpec.iso("C", 4 * LENGTH, laplace=Laplace(nu=1.0))
z = generate(lap, seed=3).left
sos = signal.butter(4, [0.5, 2.0], btype="bandpass", fs=20.0, output="sos")
print(
    "kurtosis of the 0.5-2 cycles/m band:",
    round(stats.kurtosis(signal.sosfiltfilt(sos, z), fisher=False), 2),
    "(model 6.0)",
)

# %% [markdown]
# ## Files
# NPZ and CSV round-trip bit-exactly with the spec and seed; `.crg` is OpenCRG for
# FTire/MF-Swift/Chrono tools.

# %%
r.save("route.npz")
r.save("route.crg")
print(sorted(p for p in os.listdir(".") if p.startswith("route.")))
