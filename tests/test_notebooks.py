"""Notebooks (jupytext percent .py files) run top to bottom in quick mode, so they cannot rot.

Quick mode is the documented switch ``TRUCKROAD_QUICK=1``: shorter roads, fewer seeds.
"""

import os
import subprocess
import sys

import pytest

from conftest import ROOT

NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_in_quick_mode(path, tmp_path):
    env = dict(os.environ, TRUCKROAD_QUICK="1", MPLBACKEND="Agg")
    out = subprocess.run(
        [sys.executable, str(path)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-3000:]


def test_there_are_notebooks():
    assert any(p.stem == "01_roads" for p in NOTEBOOKS)
