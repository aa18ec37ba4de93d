"""Layer contracts: stages import only downward, and no module imports another's privates.

The picture in README.md is the data flow: road -> vehicle/sim -> sensors/can -> estimator
-> validation/env -> cli. This test reads every module's import statements (including the
function-local ones, which an import-time check would miss) with :mod:`ast` and checks them
against the rank of each stage below. A stage may import its own modules and any stage of a
lower rank, never a higher or equal one; moving a stage means changing ``RANK`` here, which
makes the change visible in review.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "truckroad_sim"

#: Rank of each top-level module or subpackage of truckroad_sim (lower = more basic).
RANK = {
    # foundations
    "constants": 0,
    "thesis": 0,
    "arrays": 1,
    "config": 1,
    "provenance": 1,
    "resources": 1,
    "limits": 1,
    "io": 2,
    "figures": 3,
    # stages, in the order of the data flow
    "road": 4,
    "sensors": 4,
    "estimator": 5,
    "vehicle": 5,
    "scenario": 6,  # composes the stages' configurations (road spec, vehicle params)
    "sim": 6,
    "can": 6,
    "validation": 7,
    "env": 7,
    "cli": 8,
    "__main__": 9,
}


def _modules() -> list[tuple[str, Path]]:
    out = []
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append((".".join(parts), p))
    return out


def _stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(module: str, path: Path) -> list[tuple[str, str, int]]:
    """(imported module, imported name or '', line) of every truckroad_sim import."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "truckroad_sim":
                found += [(target, a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.Import):
            found += [
                (a.name, "", node.lineno)
                for a in node.names
                if a.name.split(".")[0] == "truckroad_sim"
            ]
    return found


MODULES = _modules()


def test_every_stage_has_a_rank() -> None:
    stages = {_stage(m) for m, _ in MODULES} - {"__init__"}
    assert stages <= set(RANK), f"give these a rank in RANK: {sorted(stages - set(RANK))}"


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_imports_point_down(module: str, path: Path) -> None:
    here = _stage(module)
    if here == "__init__":
        # The package root only re-exports the version and registers the Gymnasium ids
        # lazily (the architecture test checks that importing it loads no engine).
        return
    bad = []
    for target, _, line in _imports(module, path):
        there = _stage(target)
        if there in (here, "__init__"):
            continue
        if RANK[there] >= RANK[here]:
            bad.append(f"{path.name}:{line} imports {target} ({there}, rank {RANK[there]})")
    assert not bad, f"{module} (rank {RANK[here]}) imports upward or sideways:\n" + "\n".join(bad)


@pytest.mark.parametrize(("module", "path"), MODULES, ids=[m for m, _ in MODULES])
def test_no_private_imports_across_modules(module: str, path: Path) -> None:
    bad = [
        f"{path.name}:{line} imports {name} from {target}"
        for target, name, line in _imports(module, path)
        if name.startswith("_") and not name.endswith("__") and target != module
    ]
    assert not bad, "\n".join(bad)
