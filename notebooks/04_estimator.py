# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 04 · The estimator: road class from a level signal (thesis chapters 3, 5, 6)
#
# Method 1 estimates the road PSD through the inverse quarter-car,
# `Phi_U(n) = v Phi_Y(f) / |G(i 2 pi f)|^2`, and classifies it per ISO 8608 (line fit over
# the thesis band 0.02 .. 1/(2 pi) cycles/m, and RMS in 2^-3.5 .. 2^-2.5). Method 2 is a
# band-pass RMS ride index. Everything here runs without MuJoCo: the "truck" is the linear
# quarter-car driven open loop over generated roads (the oracle), so the truth is known.
#
# `TRUCKROAD_QUICK=1` makes it fast (fewer seeds, shorter drives); the test suite runs it so.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np
import scipy.signal

from truckroad_sim.estimator import (
    THESIS_BAND,
    Method1Config,
    QuarterCar,
    drive_open_loop,
    estimate_along,
    method1,
    method1_signal,
    method2,
    method2_compensated,
    rts_smooth,
    sensitivity,
    simulate_level,
)
from truckroad_sim.estimator.plot import plot_along, plot_estimate, plot_sensitivity
from truckroad_sim.road import RoadSpec, Segment, classify, fit_line, generate

QUICK = os.environ.get("TRUCKROAD_QUICK") == "1"
SEEDS = range(2 if QUICK else 10)
LENGTH = 1000.0  # m

# %% [markdown]
# ## The quarter-car of thesis 3.1.1 (with the erratum B = kt/Mus)

# %%
model = QuarterCar()
print("poles [rad/s]:", np.round(model.poles(), 3))
print("damped frequencies [Hz]:", np.round(model.damped_frequencies(), 3), "(thesis: 1.52, 7.12)")
print("damping ratios:", np.round(model.damping_ratios(), 3))
f = np.geomspace(0.05, 30, 400)
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.loglog(f, np.abs(model.response(f)))
ax.set_xlabel("f [Hz]")
ax.set_ylabel("|G| road height -> deflection")
ax.grid(True, which="both", lw=0.3)
plt.show()

# %% [markdown]
# ## The open-loop oracle: classes, speeds, sample rates, seeds
# The error is reported two ways: against the true road over the same bands (the
# estimator's own error) and against the ISO ground truth `classify(road)` (which adds the
# realisation's difference between the thesis band and the ISO band).

# %%
print("class  v[m/s]  fs[Hz]  est  true  err_same_bands[dB]  err_vs_ISO[dB]  w_free")
for k, iso_class in enumerate("ABCDE"):
    for v, fs in [(10.0, 100.0), (25.0, 100.0), (25.0, 10.0)]:
        errs, errs_iso, hits, ws = [], [], 0, []
        for seed in SEEDS:
            road, sig = drive_open_loop(iso_class, LENGTH, v, fs, 100 * k + seed)
            r = method1_signal(sig, model)
            truth = classify(road)
            same = classify(road, fit_range=r.fit_range, fit_bands=r.fit_bands)
            errs.append(r.gd_n0_db - fit_line(same.third_octave, r.fit.used).gd_n0_db)
            errs_iso.append(r.gd_n0_db - truth.fit.gd_n0_db)
            hits += r.iso_class == truth.iso_class
            ws.append(r.free_fit.waviness)
        print(
            f"  {iso_class}    {v:5.1f}  {fs:6.1f}   {hits}/{len(SEEDS)}      "
            f"{np.max(np.abs(errs)):5.2f} (max)       {np.max(np.abs(errs_iso)):5.2f} (max)"
            f"     {np.min(ws):.2f}..{np.max(ws):.2f}"
        )

# %%
road, sig = drive_open_loop("C", 2000.0, 20.0, 50.0, seed=1)
r = method1_signal(sig, model)
print(r.summary())
plot_estimate(r, classify(road), title="class C road, 20 m/s, 50 Hz")
plt.show()

# %% [markdown]
# ## Guards: what the signal cannot carry (thesis chapter 5)
# An ECU low-pass at 0.2 Hz (thesis 5.2). Declared, the bands are refused; undeclared,
# the estimate falls far too steeply for any road and is flagged.

# %%
sos = scipy.signal.butter(2, 0.2, fs=50.0, output="sos")
y = scipy.signal.sosfilt(sos, sig.level)[::5]  # 10 Hz
declared = method1(y, 10.0, 20.0, model, ecu_cutoff=0.2)
undeclared = method1(y, 10.0, 20.0, model)
print("declared:  ", declared.iso_class, declared.errors)
print("undeclared:", undeclared.iso_class, "valid =", undeclared.valid, undeclared.errors)

# 10 Hz and 0.1 mm without extra filtering (thesis 5.1, 5.2): enough
road_b, sig_b = drive_open_loop("B", 2000.0, 25.0, 10.0, seed=2)
yq = np.round(sig_b.level / 1e-4) * 1e-4
rq = method1(yq, 10.0, 25.0, model, resolution=1e-4)
print(f"10 Hz, 0.1 mm: class {rq.iso_class} (true {classify(road_b).iso_class}), valid {rq.valid}")
for x in rq.refused:
    print("  ", x)

# %% [markdown]
# ## The ISO band needs a high sample rate (f_min = 2 v n_max)

# %%
for fs in (20.0, 200.0):
    _, s2 = drive_open_loop("C", 2000.0, 20.0, fs, seed=3)
    ri = method1_signal(s2, model, Method1Config.iso())
    print(f"fs = {fs:g} Hz: class {ri.iso_class}, {int(ri.fit.used.sum())} octaves used")

# %% [markdown]
# ## Method 2: the band-pass RMS index, and its speed/load-compensated variant
# The thesis's index ranks roads but depends on speed and load. The compensated variant
# (thesis chapter 7, never evaluated there) applies `T G^-1` with a speed-following band and
# gives an equivalent Gd(n0) independent of both.

# %%
heavy = QuarterCar.from_axle_load(9000.0)
road_c = generate(RoadSpec.iso("C", 1500.0), 30)
true_db = classify(road_c, fit_range=THESIS_BAND, fit_bands="third").fit.gd_n0_db
print(f"true Gd(n0) in the thesis band: {true_db:.2f} dB")
for v, m, label in [
    (10.0, model, "laden 10 m/s"),
    (25.0, model, "laden 25 m/s"),
    (20.0, heavy, "9 t axle 20 m/s"),
]:
    s3 = simulate_level(road_c, v, 100.0, m)
    plain = method2(s3.level, 100.0)
    comp = method2_compensated(s3.level, 100.0, v, m)
    print(
        f"{label:16s} index {plain.rms * 1e3:6.3f} mm   compensated {comp.gd_n0_db:6.2f} dB, "
        f"class {comp.iso_class}"
    )
for c in "ABCDE":
    _, s4 = drive_open_loop(c, 1000.0, 20.0, 100.0, seed=5)
    print(f"class {c}: Method 2 index {method2(s4.level, 100.0).rms * 1e3:.3f} mm")

# %% [markdown]
# ## Along a drive: every 250 m over 500 m windows

# %%
route = generate(
    RoadSpec(segments=(Segment(1500.0, iso_class="B"), Segment(1500.0, iso_class="D"))), 40
)
s5 = simulate_level(route, 20.0, 50.0)
along = estimate_along(s5, step=250.0, window=500.0)
print(list(zip(along.start.tolist(), along.iso_class, strict=True)))
plot_along(along)
plt.show()

# %% [markdown]
# ## The thesis's RTS smoother (5.4)
# With Q = 1, R = 150 I (only the ratio matters) the smoother is a fixed low-pass at about
# 0.05 fs (-4.7 dB at 0.05 fs, -21 dB at 0.1 fs): at 20 Hz about 1 Hz. On its own it does not
# explain the thesis's 0.1 Hz limit (the ELC signal was already low-passed in the ECU).

# %%
n_t = np.arange(20000)
for fn in (0.01, 0.02, 0.05, 0.1):
    s_in = np.sin(2 * np.pi * fn * n_t)
    gain = np.std(rts_smooth(s_in)[2000:-2000]) / np.std(s_in[2000:-2000])
    print(f"f = {fn:.2f} fs: amplitude gain {gain:.3f}")
for fs_r in (50.0, 20.0):
    _, s6 = drive_open_loop("C", 2000.0, 20.0, fs_r, seed=1)
    raw = method1_signal(s6, model)
    rs = method1(rts_smooth(s6.level), fs_r, 20.0, model)
    print(
        f"fs = {fs_r:g} Hz: raw {raw.gd_n0_db:.2f} dB (w {raw.free_fit.waviness:.2f}); smoothed "
        f"{rs.gd_n0_db:.2f} dB (w {rs.free_fit.waviness:.2f}), class {rs.iso_class}, "
        f"valid {rs.valid}"
    )

# %% [markdown]
# ## Sensitivity (thesis chapter 6) from exact derivatives
# With the model of 3.1.1 a 10 % error in ks gives 20 % at low frequency (g ~ (ks/Ms)^2),
# not the thesis's 40 %; the thesis's printed (garbled) eq. 6.4 reproduces its 40 %.

# %%
sens = sensitivity(model, rel_error=0.1)
printed = sensitivity(model, rel_error=0.1, formula="thesis-printed")
for w in (0.1, 10.0, 300.0):
    print(
        f"omega = {w:5.1f} rad/s  exact:  "
        + "  ".join(f"{k} {100 * v:+5.1f}%" for k, v in sens.at(w).items())
    )
    print(
        "                    printed: "
        + "  ".join(f"{k} {100 * v:+5.1f}%" for k, v in printed.at(w).items())
    )
print(f"speed error incl. the n = f/v mapping on a w = 2 road: {100 * sens.speed_mapped:+.1f}%")
fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
plot_sensitivity(sens, axes[0], title="exact model (section 3.1.1)")
plot_sensitivity(printed, axes[1], title="thesis's printed eq. 6.4")
plt.show()
