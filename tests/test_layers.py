"""The import graph runs downhill (docs/design.md §8): read from the source with ast, not by importing.

Every module of ``src/terrell`` belongs to a floor; it may import the floors below its own and its own
package, never a floor above, nor a neighbour on its floor. No module but the CLI's imports terrell
inside a function (the CLI defers its heavy imports so that ``--help`` stays fast).

:data:`FLOORS` is the one list of floors: the floors design §8 and the layout page
(docs/guide/layout.md) show are read from their text and must equal it, package by package (a module
split or renamed inside its package changes none of them).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

#: Floors, bottom first: each package's floor (docs/design.md §8).
FLOORS: dict[str, int] = {
    "terrell.errors": 0,
    "terrell.jit": 0,
    "terrell.constants": 0,
    "terrell.options": 1,
    "terrell.physics": 2,
    "terrell.colour": 2,
    "terrell.projections": 2,
    "terrell.sampling": 3,
    "terrell.io": 3,
    "terrell.sky": 3,
    "terrell.plan": 3,
    "terrell.stitch": 4,
    "terrell.sources": 5,
    "terrell.render": 6,
    "terrell.film": 7,
    "terrell.viewer": 7,
    "terrell.cli": 8,
    "terrell.widget": 8,  # the notebook widget: the viewer's page in a notebook (terrell[notebook])
    "terrell": 9,  # the package root and __main__
}

#: Packages allowed to import function-locally (deferred, for a fast start).
DEFERRING = {"terrell.cli"}


def _package(module: str) -> str:
    """The FLOORS key a module belongs to: its first two name parts, or the root."""
    parts = module.split(".")
    name = ".".join(parts[:2])
    return name if name in FLOORS else "terrell"


def _imports() -> list[tuple[str, str, int, bool]]:
    """(importing module, imported terrell module, line, inside a function) for every import."""
    found = []
    for file in sorted((SRC / "terrell").rglob("*.py")):
        module = ".".join(file.relative_to(SRC).with_suffix("").parts)
        if module.endswith(".__init__"):
            module = module[: -len(".__init__")]
        tree = ast.parse(file.read_text(encoding="utf-8"))
        functions = [node for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]
        local = {id(node) for function in functions for node in ast.walk(function)}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                # terrell imports absolutely: a relative import is reported as such (test below).
                names = [("." * node.level) + (node.module or "")] if node.level else [node.module or ""]
                if names == ["terrell"]:
                    # "from terrell import options" imports the module terrell.options.
                    names = [f"terrell.{alias.name}" for alias in node.names]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            else:
                continue
            for name in names:
                if name == "terrell" or name.startswith("terrell.") or name.startswith("."):
                    found.append((module, name, node.lineno, id(node) in local))
    return found


IMPORTS = _imports()


def test_the_graph_was_read():
    # The walk found the package's modules and their imports (a broken walk would pass everything).
    assert len({module for module, *_ in IMPORTS}) > 30
    assert ("terrell.render.loop", "terrell.sampling.kernels") in {(a, b) for a, b, *_ in IMPORTS}


def test_imports_run_downhill():
    uphill = [
        f"{module}:{line} (floor {FLOORS[_package(module)]}) imports {imported} (floor {FLOORS[_package(imported)]})"
        for module, imported, line, _ in IMPORTS
        if _package(module) != _package(imported) and FLOORS[_package(imported)] >= FLOORS[_package(module)]
    ]
    assert not uphill, "imports that do not run downhill (docs/design.md §8):\n" + "\n".join(uphill)


def test_imports_are_absolute():
    relative = [
        f"{module}:{line} imports {imported}" for module, imported, line, _ in IMPORTS if imported.startswith(".")
    ]
    assert not relative, "relative imports (terrell imports absolutely, so the graph reads plainly):\n" + "\n".join(
        relative
    )


def test_no_function_local_imports_outside_the_cli():
    local = [
        f"{module}:{line} imports {imported}"
        for module, imported, line, inside in IMPORTS
        if inside and _package(module) not in DEFERRING
    ]
    assert not local, "terrell imported inside functions:\n" + "\n".join(local)


def test_every_package_has_a_floor():
    packages = {_package(module) for module, *_ in IMPORTS} | {_package(imported) for _, imported, *_ in IMPORTS}
    top_level = {
        f"terrell.{p.stem if p.is_file() else p.name}"
        for p in (SRC / "terrell").iterdir()
        if (p.is_dir() and (p / "__init__.py").exists())
        or (p.suffix == ".py" and p.stem not in ("__init__", "__main__"))
    }
    assert top_level <= set(FLOORS), f"packages without a floor: {sorted(top_level - set(FLOORS))}"
    assert packages <= set(FLOORS)


def _floor_key(name: str) -> str:
    """The FLOORS key a name in a document's list of floors stands for (``render/``, ``sources.py``,
    ``cli``; ``__init__.py``, ``__main__`` and ``terrell`` are the package root)."""
    stem = name.removesuffix("/").removesuffix(".py")
    return "terrell" if stem in ("terrell", "__init__", "__main__") else f"terrell.{stem}"


def _design_floors() -> list[tuple[str, int]]:
    """The floors of design §8's block: one line a floor, its number and then its packages (each
    package's own note in parentheses)."""
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    section = text.split("\n## 8. ", 1)[1].split("\n## ", 1)[0]
    block = section.split("```", 2)[1]
    found = []
    for line in block.splitlines():
        if match := re.fullmatch(r" ?(\d+)  (.+)", line):
            names = re.sub(r"\([^)]*\)", " ", match[2])
            found += [(_floor_key(name), int(match[1])) for name in re.split(r"[\s,]+", names.strip())]
    return found


def _layout_floors() -> list[tuple[str, int]]:
    """The floors of the layout page's ``src/terrell/`` tree: a line that starts with its packages (``film/,
    viewer/``) gives their floor next; continuation lines and ``data/`` give none."""
    text = (ROOT / "docs" / "guide" / "layout.md").read_text(encoding="utf-8")
    tree = text.split("\nsrc/terrell/", 1)[1].split("```", 1)[0]
    found = []
    for match in re.finditer(r"^  ([\w./]+(?:, [\w./]+)*) +(\d+)  ", tree, re.MULTILINE):
        found += [(_floor_key(name), int(match[2])) for name in match[1].split(", ")]
    return found


@pytest.mark.parametrize("document", [_design_floors, _layout_floors], ids=["design §8", "guide/layout.md"])
def test_the_docs_show_the_floors_enforced_here(document):
    shown: dict[str, set[int]] = {}
    for package, floor in document():
        shown.setdefault(package, set()).add(floor)
    assert shown == {package: {floor} for package, floor in FLOORS.items()}, (
        f"{document.__doc__.split(':')[0]} does not show FLOORS: "
        f"missing {sorted(set(FLOORS) - set(shown))}, extra {sorted(set(shown) - set(FLOORS))}, "
        f"differing {sorted(p for p in set(shown) & set(FLOORS) if shown[p] != {FLOORS[p]})}"
    )
