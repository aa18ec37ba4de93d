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
# # 03 · The ECU level signal and the CAN bus
#
# The thesis's level sensor exists twice: as an analog signal logged at 500 Hz, and as
# what the air-suspension ECU puts on the J1939 bus. This notebook simulates a drive,
# runs it through the three signal-chain presets (`analog`, `spec`: 10 Hz / 0.1 mm, and
# `thesis_observed`: 20 Hz / 1 mm / 0.2 Hz low-pass), compares their PSDs, and encodes the
# drive into a BLF log that is read back and decoded with the shipped DBC.
#
# `TRUCKROAD_QUICK=1` (used by the test suite) shortens the drive.

# %%
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy import signal

from truckroad_sim.can import decode, encode, read_log, write_log
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.scenario import ANALOG_TIMESTEP
from truckroad_sim.sensors import bus_signals_from_drive, chain_preset
from truckroad_sim.sim import simulate

QUICK = os.environ.get("TRUCKROAD_QUICK") == "1"
SPEED = 22.0  # m/s
LENGTH = 400.0 if QUICK else 3000.0  # m of road
rng = np.random.default_rng(2009)

# %% [markdown]
# ## A drive over class C with the thesis truck

# %%
road = generate(RoadSpec.iso("C", LENGTH), seed=rng)
# RK4 at 1 ms: the analog chain's 300 Hz anti-alias filter needs an input above 600 Hz
drive = simulate(
    road, SPEED, "thesis", integrator="RK4", timestep=ANALOG_TIMESTEP, case="notebook_03"
)
print(f"{drive.t[-1]:.1f} s simulated, {drive.t.size} records at {1 / drive.dt:.0f} Hz")

# %% [markdown]
# ## Three versions of the same level signal

# %%
chains = {name: chain_preset(name) for name in ("analog", "spec", "thesis_observed")}
sampled = {name: c.apply(drive.t, drive.level, rng, drive.speed) for name, c in chains.items()}

fig, ax = plt.subplots(figsize=(10, 3.5), layout="constrained")
window = (drive.t > 5) & (drive.t < 10)
ax.plot(drive.t[window], 1e3 * drive.level[window], color="0.7", lw=2, label="truth (1 kHz)")
for name, s in sampled.items():
    sel = (s.t > 5) & (s.t < 10)
    ax.step(s.t[sel], 1e3 * s.value[sel], where="post", label=f"{name} ({s.fs:g} Hz)")
ax.set_xlabel("time [s]")
ax.set_ylabel("rear-left level [mm]")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## Their PSDs
# The `spec` chain reproduces the analog PSD up to its Nyquist frequency (5 Hz), which is
# what Method 1 needs (thesis figure 5.1: correct up to about 4 Hz). The observed ECU
# signal is correct only far below 1 Hz (thesis section 5.2).

# %%
fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
for name, s in sampled.items():
    _, v = s.uniform()
    nper = min(v.size, int(20 * s.fs))
    f, p = signal.welch(v - v.mean(), fs=s.fs, nperseg=nper)
    ax.loglog(f[1:], p[1:], label=f"{name} ({s.fs:g} Hz)")
ax.set_xlabel("frequency [Hz]")
ax.set_ylabel("level PSD [m²/Hz]")
ax.grid(True, which="both", lw=0.3)
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## Onto the bus and back
# Every message gets its own schedule (a fixed random phase, about ±1.5 ms jitter);
# the front axle is leaf-sprung, so its level and pressure are sent as "not available".

# %%
bus = bus_signals_from_drive(drive, rng, "spec", "spec")
frames = encode(bus, rng)
with tempfile.TemporaryDirectory() as tmp:
    log_path = write_log(frames, Path(tmp) / "drive.blf")
    log = decode(read_log(log_path))
print(log.summary())

t_rl, rl = log.series("ASC3.RelativeLevelRearAxleLeft")  # seconds, metres
fig, ax = plt.subplots(figsize=(10, 3.5), layout="constrained")
t0 = frames.t[0]
ax.plot(drive.t, 1e3 * drive.level, color="0.7", lw=2, label="truth")
ax.step(t_rl + t0, 1e3 * rl, where="post", label="decoded ASC3 rear left")
ax.set_xlim(5, 10)
ax.set_xlabel("time [s]")
ax.set_ylabel("level [mm]")
ax.legend(fontsize=8)
plt.show()
