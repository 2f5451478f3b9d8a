"""docs/design.md stays the project's own: its module map matches the package, and no file points elsewhere."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "cvxtopp"
DESIGN = ROOT / "docs" / "design.md"
#: references that must not appear anywhere (written in two pieces so that this file does not contain them)
FORBIDDEN = ("DESIGN " + "§", "../" + "shared")
#: where the project's files live (generated reports are rebuilt from code and are not scanned)
SCANNED = ("src", "tests", "benchmarks", "docs", "README.md", "pyproject.toml")


def package_modules(package: Path = PACKAGE) -> set[str]:
    """Every module of the package by its dotted name; a package's ``__init__.py`` is the package's name.

    Walks the file tree (nothing is imported): a ``.py`` file counts when every folder from it up to the
    package root has an ``__init__.py``.
    """
    modules = set()
    for path in package.rglob("*.py"):
        rel = path.relative_to(package.parent)
        folders = [package.parent.joinpath(*rel.parts[:i]) for i in range(1, len(rel.parts))]
        if not all((folder / "__init__.py").is_file() for folder in folders):
            continue  # e.g. a script in a data folder: not a module of the package
        parts = list(rel.with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules.add(".".join(parts))
    return modules


def module_map(text: str) -> set[str]:
    """The dotted names in the first column of the table under the ``## Module map`` heading."""
    match = re.search(r"^## Module map[ \t]*\n(.*?)(?=^## |\Z)", text, flags=re.M | re.S)
    assert match, "docs/design.md has no '## Module map' section"
    names = re.findall(r"^\|\s*`(cvxtopp(?:\.\w+)*)`\s*\|", match.group(1), flags=re.M)
    assert names, "the module map has no rows of the form | `cvxtopp.name` | … |"
    duplicated = sorted({n for n in names if names.count(n) > 1})
    assert not duplicated, f"modules listed twice in the module map: {duplicated}"
    return set(names)


def test_module_map_lists_every_module_and_only_those() -> None:
    modules = package_modules()
    assert {"cvxtopp", "cvxtopp.api", "cvxtopp.formulations", "cvxtopp.formulations.socp"} <= modules
    listed = module_map(DESIGN.read_text(encoding="utf-8"))
    missing = sorted(modules - listed)
    unknown = sorted(listed - modules)
    assert not missing, f"add rows to the module map of docs/design.md for: {missing}"
    assert not unknown, f"the module map of docs/design.md names modules that do not exist: {unknown}"


def test_design_doc_has_its_sections() -> None:
    headings = re.findall(r"^## (.+?)\s*$", DESIGN.read_text(encoding="utf-8"), flags=re.M)
    assert headings[:4] == ["Math", "Metrics", "Data path", "Module map"]


def _files(root: Path) -> list[Path]:
    if root.is_file():
        return [root]
    return sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts)


def _offenders(roots: list[Path], exclude: tuple[Path, ...] = ()) -> list[str]:
    found = []
    for root in roots:
        for path in _files(root):
            if any(path.is_relative_to(folder) for folder in exclude):
                continue
            data = path.read_bytes()
            for needle in FORBIDDEN:
                if needle.encode() in data:
                    line = data[: data.index(needle.encode())].count(b"\n") + 1
                    found.append(f"{path.relative_to(ROOT)}:{line}: {needle!r}")
    return found


FORMULATIONS = PACKAGE / "formulations"
BENCH = PACKAGE / "bench"


@pytest.mark.parametrize(
    "area",
    ["project", "formulations", "bench"],
)
def test_no_file_refers_to_background_notes_outside_the_project(area: str) -> None:
    """No project file cites the pre-project notes (a clone has no such folder): docs/design.md replaces them."""
    if area == "formulations":
        found = _offenders([FORMULATIONS])
    elif area == "bench":
        found = _offenders([BENCH])
    else:
        found = _offenders([ROOT / name for name in SCANNED], exclude=(FORMULATIONS, BENCH))
    assert not found, "point these to docs/design.md (with the section name): " + "; ".join(found)
