"""The repository documents itself: docs/ pages, citations that a fresh clone can follow,
and the Examples sections of the main public functions, run as doctests."""

import doctest
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Everything a clone holds that a reader might follow (text files only).
SCANNED = ["src", "tests", "models", "docs", "notebooks", "benchmarks", "examples", "scenarios"]
TOP = ["README.md", "pyproject.toml", ".ci/run", ".gitignore"]
SUFFIXES = {".py", ".md", ".toml", ".xml", ".txt", ".dbc", ".cfg", ".ini", ".sh", ""}

# Spelled in pieces so that this file does not match itself.
OUTSIDE = [
    re.compile("/" + "work/"),
    re.compile("/" + "home/"),
    re.compile(r"\.\./" + "shared"),
    re.compile("shared/" + "reference"),
    re.compile("NOTES" + r"\.md"),
]
MD_MENTION = re.compile(r"[A-Za-z0-9_./-]*[A-Za-z0-9_-]+\.md\b")


def _files():
    for top in TOP:
        if (ROOT / top).is_file():
            yield ROOT / top
    for d in SCANNED:
        for p in sorted((ROOT / d).rglob("*")):
            if p.is_file() and p.suffix in SUFFIXES and "__pycache__" not in p.parts:
                yield p


def test_no_path_outside_the_repository_and_no_notes_files():
    hits = []
    for p in _files():
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), start=1):
            if any(rx.search(line) for rx in OUTSIDE):
                hits.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()[:90]}")
    assert not hits, "paths outside the repository or notes files:\n" + "\n".join(hits)


def test_every_markdown_file_mentioned_is_in_the_repository():
    # a cited .md must resolve from the repository root or from the citing file
    missing = []
    for p in _files():
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), start=1):
            for name in MD_MENTION.findall(line):
                if "://" in line and name in line.split("://", 1)[1]:
                    continue  # a URL names a page, not a file of this repository
                if not ((ROOT / name).is_file() or (p.parent / name).is_file()):
                    missing.append(f"{p.relative_to(ROOT)}:{i}: {name}")
    assert not missing, "cited files not in the repository:\n" + "\n".join(missing)


DOCS = ["docs/architecture.md", "docs/modelling.md", "docs/iso8608.md", "docs/estimator.md"]


@pytest.mark.parametrize("page", DOCS)
def test_docs_pages_exist_and_their_links_resolve(page):
    text = (ROOT / page).read_text()
    assert len(text) > 2000, f"{page} is a stub"
    for target in re.findall(r"\]\(([^)#]+)\)", text):
        if "://" not in target:
            assert (ROOT / page).parent.joinpath(target).resolve().is_file(), f"{page}: {target}"


def test_docs_cite_public_sources_by_name():
    text = "\n".join((ROOT / p).read_text() for p in DOCS)
    for source in (
        "Lundström",
        "LiTH-ISY-EX--09/4227--SE",
        "ISO 8608:2016",
        "ISO 2631-1",
        "96/53/EC",
    ):
        assert source in text, source


def test_architecture_page_names_every_stage():
    text = (ROOT / "docs/architecture.md").read_text()
    pkg = ROOT / "src" / "truckroad_sim"
    stages = sorted(p.name for p in pkg.iterdir() if (p / "__init__.py").is_file())
    assert stages, "no subpackages found"
    for stage in stages:
        assert f"`{stage}`" in text, f"the architecture page does not describe {stage}/"


#: Modules whose public functions carry Examples sections, run as doctests.
DOCTESTED = {
    "truckroad_sim.road.generate": ["generate"],
    "truckroad_sim.road.classify": ["classify"],
    "truckroad_sim.road.spec": ["RoadSpec"],
    "truckroad_sim.estimator.along": ["estimate"],
    "truckroad_sim.estimator.signals": ["LevelSignal"],
    "truckroad_sim.estimator.sampling": ["on_schedule"],
}


@pytest.mark.parametrize("module", sorted(DOCTESTED))
def test_examples_run_as_doctests(module):
    mod = importlib.import_module(module)
    for name in DOCTESTED[module]:
        assert "Examples\n" in (getattr(mod, name).__doc__ or ""), f"{module}.{name}: no Examples"
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 3 * len(DOCTESTED[module]) - 1
    assert result.failed == 0
