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
# # 05 · Closed-loop validation: one study, step by step
#
# A study is a sweep file: a base scenario, a grid of overrides and seeds. Every case runs
# the whole chain (road -> MuJoCo truck -> level signal -> estimator) and is compared with
# the ground truth of the road the rear-left wheel actually drove over. This notebook runs
# the bundled `ecu_signal` study (thesis claims T5 and T6: what the ECU's real signal does
# to Method 1 and Method 2), looks at its rows, and judges the claims.
#
# `TRUCKROAD_QUICK=1` (the test suite's switch) runs a 4-case cut of it.

# %%
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from truckroad_sim.resources import scenarios_dir
from truckroad_sim.validation.claims import judge_all
from truckroad_sim.validation.report import confusion, write_report
from truckroad_sim.validation.runner import run_sweep
from truckroad_sim.validation.sweep import load_sweep

QUICK = os.environ.get("TRUCKROAD_QUICK") == "1"
study = scenarios_dir() / "studies" / "ecu_signal.toml"
print(study.read_text())

# %% [markdown]
# ## Expand and run
# Cases of one seed index share the road realisation (common random numbers), so the
# difference between the `spec` and `thesis_observed` chains is the chain's, not the road's.

# %%
sweep = load_sweep(study)
print(f"{sweep.n_cases} cases; first: {sweep.cases()[0].overrides}")
out = Path(tempfile.mkdtemp()) / "ecu_signal"
run = run_sweep(sweep, out, limit=4 if QUICK else None)
table = run.table
print(f"ran {run.ran} cases in {run.wall:.1f} s, {run.failed} failed")

# %% [markdown]
# ## The rows
# One row per case: inputs, the true class of the driven road, both methods' estimates.
# Method 1 is either valid or refused by one of its guards (an undeclared ECU low-pass,
# the quantisation floor, the non-linear regime, too much speed variation); a refused
# estimate has no trustworthy class and its row says why (`m1_errors`).


# %%
def db(x) -> str:
    """An error in dB, or 'n/a' where Method 1 gave none (refused outright)."""
    return "   n/a" if x is None or x != x else f"{x:+6.1f}"


for r in table.rows()[:8]:
    print(
        f"{r['level_chain']:16s} {r['speed']:5.1f} m/s  true {r['true_class']}  "
        f"Method 1 {r['m1_class'] or '-'} ({db(r['m1_error_db'])} dB, "
        f"{'valid' if r['m1_valid'] else 'REFUSED'})  Method 2 {1e3 * r['m2_rms']:6.3f} mm"
    )
    if not r["m1_valid"]:
        print(f"    refused: {r['m1_errors'] or 'no class'}")

# %% [markdown]
# ## Confusion and ranking

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
chains = np.array([str(c) for c in table["level_chain"]])
for ax, chain in zip(axes, ("spec", "thesis_observed"), strict=True):
    sub = table.where(chains == chain)
    if len(sub) == 0:
        ax.set_axis_off()
        continue
    labels, counts = confusion(sub)
    ax.imshow(counts, cmap="Blues")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("Method 1 class")
    ax.set_ylabel("true class")
    ax.set_title(chain)
plt.show()

fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
for chain in sorted(set(chains)):
    sel = chains == chain
    ax.loglog(
        np.array(table["true_gd_n0"])[sel] * 1e6,
        np.array(table["m2_rms"])[sel] * 1e3,
        "o",
        label=chain,
    )
ax.set_xlabel("true Gd(n0) [1e-6 m³]")
ax.set_ylabel("Method 2 index [mm]")
ax.legend()
plt.show()

# %% [markdown]
# ## The claims, judged

# %%
for v in judge_all(table, sweep.claims):
    print(f"{v.claim} {v.status.upper()}: {v.statement}\n    {v.text}")
print("report:", write_report(out))
