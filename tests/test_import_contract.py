"""The package's layered import contract (an equivalent of import-linter's "layers" contract, on the AST).

errors → robot/path → dynamics → problem → formulations → smoothing (and the API) → bench → cli: a module may
import from its own layer and the layers below, never from above, and no module takes part in an import
cycle. Imports inside functions count too (a lazy import is still a dependency); ``if TYPE_CHECKING:`` blocks
do not. The package root ``cvxtopp`` (the public facade) is outside the layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "cvxtopp"

#: layer of every module, lowest first: a module prefix → layer name (the longest prefix wins)
LAYERS = ("errors", "robot/path", "dynamics", "problem", "formulations", "smoothing", "bench", "cli")
PLACE = {
    "cvxtopp.errors": "errors",
    "cvxtopp.compiled": "errors",
    "cvxtopp.files": "errors",
    "cvxtopp.robot": "robot/path",
    "cvxtopp.joints": "robot/path",
    "cvxtopp.rnea": "robot/path",
    "cvxtopp.kinematics": "robot/path",
    "cvxtopp.path": "robot/path",
    "cvxtopp.spline": "robot/path",
    "cvxtopp.path_sources": "robot/path",
    "cvxtopp.ros": "robot/path",
    "cvxtopp.samples": "robot/path",
    "cvxtopp.trajectory": "robot/path",
    "cvxtopp.diagnose": "robot/path",
    "cvxtopp.dynamics": "dynamics",
    "cvxtopp.constraints": "dynamics",
    "cvxtopp.feasibility": "dynamics",
    "cvxtopp.result": "dynamics",
    "cvxtopp.metrics": "dynamics",
    "cvxtopp.problem": "problem",
    "cvxtopp.rows": "problem",
    "cvxtopp.memory": "problem",
    "cvxtopp.scaling": "problem",
    "cvxtopp.objectives": "problem",
    "cvxtopp.certify": "problem",
    "cvxtopp.wellposed": "problem",
    "cvxtopp.jerk_law": "problem",
    "cvxtopp.formulations": "formulations",
    "cvxtopp.smoothing": "smoothing",
    "cvxtopp.api": "smoothing",
    "cvxtopp.bench": "bench",
    "cvxtopp.bench.writing": "bench",
    "cvxtopp.cli": "cli",
    "cvxtopp.cli_terminal": "cli",
    "cvxtopp.cli_problem": "cli",
}


def modules(root: Path = SRC) -> dict[str, Path]:
    """Dotted module name → file, for every module of the package."""
    out = {}
    for file in sorted(root.rglob("*.py")):
        parts = list(file.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = file
    return out


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", "")) == "TYPE_CHECKING":
            skip.update(id(sub) for sub in ast.walk(node))
    return skip


def imports(name: str, source: str, known: set[str], is_package: bool) -> set[str]:
    """The package modules that the module ``name`` (source text ``source``) imports."""
    tree = ast.parse(source)
    skip = _type_checking_nodes(tree)
    here = name.split(".") if is_package else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            base = ".".join(here[: len(here) - node.level + 1] + [node.module or ""]) if node.level else node.module
            base = (base or "").rstrip(".")
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.add(full if full in known else base)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {m for m in found if m in known and m != name}


def graph(root: Path = SRC) -> dict[str, set[str]]:
    """Module → the package modules it imports."""
    mods = modules(root)
    known = set(mods)
    return {m: imports(m, f.read_text(), known, f.name == "__init__.py") for m, f in mods.items()}


def layer(module: str) -> int:
    """The layer index of ``module`` (KeyError when the layer map does not place it)."""
    best = max((p for p in PLACE if module == p or module.startswith(p + ".")), key=len)
    return LAYERS.index(PLACE[best])


def upward(deps: dict[str, set[str]]) -> list[str]:
    """Every import from a lower layer into a higher one, as "a (layer) imports b (layer)"."""
    out = []
    for mod, targets in sorted(deps.items()):
        if mod == "cvxtopp":
            continue
        for target in sorted(targets):
            if target != "cvxtopp" and layer(target) > layer(mod):
                out.append(f"{mod} ({LAYERS[layer(mod)]}) imports {target} ({LAYERS[layer(target)]})")
    return out


def cycles(deps: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(deps.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(deps):
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def deps() -> dict[str, set[str]]:
    return graph()


def test_every_module_has_a_layer(deps) -> None:
    unplaced = []
    for mod in deps:
        if mod == "cvxtopp":
            continue
        try:
            layer(mod)
        except ValueError:
            unplaced.append(mod)
    assert not unplaced, f"add these modules to PLACE: {unplaced}"


def test_no_module_imports_from_a_higher_layer(deps) -> None:
    assert upward(deps) == []


def test_no_import_cycles(deps) -> None:
    assert cycles(deps) == []


def test_the_contract_catches_an_upward_import_and_a_cycle(deps) -> None:
    """The checks themselves: an added upward import (problem → formulations) and a cycle are reported."""
    source = "from .formulations.socp import SocpModel\n"
    found = imports("cvxtopp.problem", source, set(deps), False)
    assert found == {"cvxtopp.formulations.socp"}
    doctored = {**deps, "cvxtopp.problem": deps["cvxtopp.problem"] | found}
    assert upward(doctored) == ["cvxtopp.problem (problem) imports cvxtopp.formulations.socp (formulations)"]
    looped = {**deps, "cvxtopp.dynamics": deps["cvxtopp.dynamics"] | {"cvxtopp.problem"}}
    assert any({"cvxtopp.dynamics", "cvxtopp.problem"} <= set(cycle) for cycle in cycles(looped))
    lazy = "def f():\n    from ..bench import runner\n"
    assert imports("cvxtopp.smoothing.bezier", lazy, set(deps), False) == {"cvxtopp.bench.runner"}
    typed = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .api import solve\n"
    assert imports("cvxtopp.problem", typed, set(deps), False) == set()
