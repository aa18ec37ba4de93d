"""The README's ride-height numbers come from ``results/ride_height/summary.json``.

``examples/ride_height_results.py`` regenerates the summary (about 15 min per variant,
not run here); this test fails when the README's table or sentences and the committed
summary disagree, and checks the summary's own invariants: the bound is above every
baseline and agent in mean, and no run beats it on any route.
"""

from __future__ import annotations

import json

import numpy as np
import pytest


@pytest.fixture
def summary(repo_root):
    return json.loads((repo_root / "results/ride_height/summary.json").read_text())


def _rows(summary, variant):
    return {r["policy"]: r for r in summary["rows"] if r["variant"] == variant}


def _ci(r) -> str:
    return f"{r['return']:.2f} [{r['return_lo']:.2f}, {r['return_hi']:.2f}]"


def test_readme_table_is_the_committed_summary(summary, repo_root) -> None:
    readme = (repo_root / "README.md").read_text()
    rows = _rows(summary, "v1")
    bound = _ci(rows["clairvoyant_bound"])
    assert f"| clairvoyant bound (best simulated schedule, see below) | {bound} |" in readme
    assert f"| fixed normal level (never docks) | {_ci(rows['fixed_normal'])} |" in readme
    assert f"| dock on arrival (what a driver does today) | {_ci(rows['dock_at_stop'])} |" in readme
    tuned = "| dock approach, tuned (dock from 150 m; = the three tuned rules) |"
    assert f"{tuned} {_ci(rows['dock_approach'])} |" in readme
    for variant, label in (("v1", "v1"), ("preview", "Preview-v1")):
        best = summary["bound"][variant]["agents"]["best_agent"]
        r = _rows(summary, variant)[best]
        assert f"| best agent on {label} ({best}) | {_ci(r)} |" in readme
    hi, lo = rows["fixed_highest"]["return"], rows["fixed_lowest"]["return"]
    assert f"| fixed +40 mm / -40 mm | {hi:.2f} / {lo:.2f} |" in readme
    g = summary["bound"]["v1"]
    assert (
        f"{g['bound_minus_best']:.2f} [{g['ci'][0]:.2f}, {g['ci'][1]:.2f}] ct per route" in readme
    )
    for variant in ("v1", "preview"):
        a = summary["bound"][variant]["agents"]
        text = f"{a['agent_minus_best_baseline']:.2f} [{a['ci'][0]:.2f}, {a['ci'][1]:.2f}]"
        assert text in readme, (variant, text)
    beaten = all(summary["bound"][v]["agents"]["beats_best_baseline"] for v in ("v1", "preview"))
    assert ("no agent beats" in readme) == (not beaten)


def test_summary_covers_both_variants_agents_and_the_bound_bounds(summary) -> None:
    for variant in ("v1", "preview"):
        rows = _rows(summary, variant)
        agents = [p for p in rows if "-ppo-" in p]
        assert len(agents) == 3, (variant, sorted(rows))
        bound = rows["clairvoyant_bound"]["return"]
        assert all(r["return"] <= bound for p, r in rows.items() if p != "clairvoyant_bound")
        assert summary["bound"][variant]["violations"] == []
        assert all(r["routes"] == 40 for r in rows.values())


def test_readme_offset_what_if_is_the_committed_runs(repo_root) -> None:
    # examples/ride_height_offsets.py wrote both files; the README's sentences quote them.
    readme = " ".join((repo_root / "README.md").read_text().split())
    val = json.loads((repo_root / "results/ride_height/offsets_validation.json").read_text())
    train = json.loads((repo_root / "results/ride_height/offsets_train64.json").read_text())

    def mean(d, off):
        r = d["returns"][f"{off:g}"]
        return sum(r) / len(r)

    assert val["provenance"]["routes"] == "v1-validation (16)"
    assert train["provenance"]["routes"] == "v1-train (64)"
    assert f"-{-mean(val, 10.0):.2f} ct per route against -{-mean(val, 0.0):.2f} at 0 mm" in readme
    assert f"would give -{-val['best_per_payload']:.2f} and -{-val['best_per_route']:.2f}" in readme
    assert f"(-{-mean(train, 10.0):.2f} against -{-mean(train, 0.0):.2f} at 0 mm)" in readme
    assert {g["best_offset_mm"] for g in train["groups"].values()} == {0.0}
    best = max(val["offsets_mm"], key=lambda o: mean(val, o))
    assert best == 10.0 and "+10 mm looks best" in readme


def test_readme_payload_trigger_what_if_is_the_committed_runs(repo_root) -> None:
    # examples/ride_height_payload_trigger.py wrote the file; the README sentence quotes it
    # and the training labels it was fitted on.
    from truckroad_sim.env.routes import frozen_route

    readme = " ".join((repo_root / "README.md").read_text().split())
    res = json.loads((repo_root / "results/ride_height/payload_trigger.json").read_text())
    labels = json.loads((repo_root / "results/ride_height/dock_teacher_labels.json").read_text())
    t = res["trigger_per_payload_m"]
    assert f"favour {t['laden_40t']:.0f} / {t['part_load']:.0f} / {t['unladen']:.0f} m" in readme
    for split in ("validation", "test"):
        r = res["splits"][split]
        lo, hi = r["difference_ci"]
        assert f"{r['difference']:+.2f} [{lo:+.2f}, {hi:+.2f}]" in readme, split
        assert hi < 0.0  # the per-payload rule loses, with its interval below zero
        tuned = r["returns"]["150"]
        assert r["mean_tuned"] == pytest.approx(sum(tuned) / len(tuned))
        rule = [r["returns"][f"{t[p]:g}"][i] for i, p in enumerate(r["payloads"])]
        assert rule == r["per_payload_rule"]
    # The labels: what 300 m gains over 150 m, per training route.
    d = labels["distances_m"]
    gain = {
        n: v["returns"][d.index(300.0)] - v["returns"][d.index(150.0)]
        for n, v in labels["routes"].items()
    }
    big = {n: g for n, g in gain.items() if g > 2.0}
    docks = sorted(abs(frozen_route(n).dock[1]) * 1e3 for n in big)
    lo, hi = min(big.values()), max(big.values())
    assert f"300 m gains {lo:.1f}-{hi:.1f} ct on {len(big)} of" in readme
    assert f"(dock changes of {docks[0]:.0f}-{docks[-1]:.0f} mm)" in readme
    i150 = d.index(150.0)
    best = [max(v["returns"]) - v["returns"][i150] for v in labels["routes"].values()]
    assert f"the median route gains {np.median(best):.3f} ct" in readme


@pytest.mark.parametrize(
    ("variant", "flags", "policies", "agent"),
    [
        ("v1", [], "fixed_normal,dock_approach", "v1-ppo-s2"),
        # the rules' runs are v1's (the preview changes what a policy sees): the agent
        ("preview", ["--preview"], "", "preview-ppo-s1"),
    ],
)
def test_committed_runs_regenerate(variant, flags, policies, agent, repo_root, tmp_path) -> None:
    # The command examples/ride_height_results.py runs (there on all 40 test routes),
    # here on one of them: a fixed level, the tuned dock rule and a shipped agent give
    # the committed returns. v1-test-005 is where the preview agents' runs depended on
    # the routes driven beside them (0.4 ct, before episode_seeds). Tolerance 1e-9
    # relative: the bellows fit's OpenBLAS kernels differ by CPU in the last digits
    # (about 1e-11 on an AMD host; bit-identical with OPENBLAS_CORETYPE=SkylakeX, see
    # the README).
    from truckroad_sim.cli.main import main

    route = "v1-test-005"
    out = tmp_path / "runs.json"
    argv = ["env", "evaluate", "--version", "v1", *flags, "--tuned", "--quiet"]
    argv += ["--policies", policies, "--policy", agent, "--routes", route]
    argv += ["--threads", "1", "--json", str(out)]
    assert main(argv) == 0
    got = {r["policy"]: r["reward"] for r in json.loads(out.read_text())["runs"]}
    committed = json.loads((repo_root / f"results/ride_height/{variant}.json").read_text())
    want = {r["policy"]: r["reward"] for r in committed["runs"] if r["route"] == route}
    assert len(got) == len([p for p in policies.split(",") if p]) + 1
    for key, value in got.items():
        assert value == pytest.approx(want[key], rel=1e-9, abs=1e-9), key
