"""The docs: the example notebook pages (docs/notebook_pages.py, run by docs/conf.py on each build), and
the names of terrell's modules, objects and files in the prose, which the build's -n does not check
(it checks only roles such as ``{py:func}``; a module moved or split leaves the prose behind)."""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NOTEBOOKS = sorted((DOCS / "examples").glob("*.ipynb"))
#: The pages whose prose is checked: the site's own (the changelog's history names old modules, and
#: the generated pages of the notebooks are checked above), the README and the contributing notes.
PROSE = [
    *sorted(DOCS.glob("*.md")),
    *sorted((DOCS / "guide").glob("*.md")),
    ROOT / "README.md",
    ROOT / "CONTRIBUTING.md",
]

_spec = importlib.util.spec_from_file_location("notebook_pages", DOCS / "notebook_pages.py")
assert _spec is not None and _spec.loader is not None
notebook_pages = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(notebook_pages)


def _source(cell: dict) -> str:
    return "".join(cell["source"]).strip("\n")


def test_there_are_notebooks():
    assert [path.name for path in NOTEBOOKS] == ["viewer-widget.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_every_cell_is_on_the_page_in_order(path):
    notebook = json.loads(path.read_text(encoding="utf-8"))
    page = notebook_pages.notebook_to_myst(notebook, path.name)
    assert f"{{download}}`Download the notebook <{path.name}>`" in page
    assert re.match(r"% .*\n\n# \S", page), "the page opens with its title (after a comment)"
    at = 0
    for number, cell in enumerate(notebook["cells"]):
        source = _source(cell)
        if cell["cell_type"] == "markdown":
            # the first cell's title line comes before the download link, the rest of it after
            for part in source.split("\n", 1) if number == 0 else [source]:
                found = page.find(part.strip("\n"), at)
                assert found >= 0, f"markdown cell {number} is not on the page after cell {number - 1}"
                at = found + len(part.strip("\n"))
        else:
            block = f"```python\n{source}\n```"
            found = page.find(block, at)
            assert found >= 0, f"code cell {number} is not a python block after cell {number - 1}"
            at = found + len(block)


def test_a_fence_is_longer_than_the_backticks_in_its_cell():
    notebook = {
        "cells": [
            {"cell_type": "code", "source": ['s = """\n', "```\n", '"""'], "outputs": []},
            {
                "cell_type": "code",
                "source": "print(1)",
                "outputs": [
                    {"output_type": "stream", "name": "stdout", "text": ["1\n"]},
                    {"output_type": "execute_result", "data": {"text/plain": "2", "image/png": "..."}},
                ],
            },
        ]
    }
    page = notebook_pages.notebook_to_myst(notebook, "example.ipynb")
    assert '````python\ns = """\n```\n"""\n````' in page
    assert "```python\nprint(1)\n```\n\n```text\n1\n```\n\n```text\n2\n```" in page
    assert "\n# example\n" in page


def test_the_pages_are_written_beside_their_notebooks_and_in_the_guide(tmp_path):
    (tmp_path / "a.ipynb").write_text(json.dumps({"cells": [{"cell_type": "markdown", "source": "# A\n\ntext"}]}))
    assert notebook_pages.write_notebook_pages(tmp_path) == [tmp_path / "a.md"]
    title, download, text = (tmp_path / "a.md").read_text(encoding="utf-8").split("\n\n")[1:]
    assert (title, text) == ("# A", "text\n")
    assert download.startswith("{download}`Download the notebook <a.ipynb>`")
    toctree = (DOCS / "guide" / "index.md").read_text(encoding="utf-8")
    for path in NOTEBOOKS:
        assert f"\n../examples/{path.stem}\n" in toctree, f"{path.name}'s page is not in the guide's toctree"


def _mentions(pattern: str) -> list[tuple[str, str]]:
    """``(where, text)`` of every match of ``pattern`` in the prose pages, ``where`` as ``file:line``."""
    found = []
    for page in PROSE:
        text = page.read_text(encoding="utf-8")
        for match in re.finditer(pattern, text):
            found.append((f"{page.relative_to(ROOT)}:{text.count(chr(10), 0, match.start()) + 1}", match[1]))
    return found


def _exists(name: str) -> bool:
    """Whether a dotted name is a terrell module, or an object or attribute in one (an instance
    attribute counts: a dataclass field, or one a method sets)."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            try:
                obj = inspect.getattr_static(obj, attr)
            except AttributeError:
                if not inspect.isclass(obj):
                    return False
                # a field, or set in a method: self.x = ... or, annotated, self.x: T = ...
                assigned = re.search(rf"\bself\.{attr}\s*(:|=(?!=))", inspect.getsource(obj))
                return attr in getattr(obj, "__annotations__", {}) or assigned is not None
        return True
    return False


def test_the_prose_names_terrell_objects_that_exist():
    mentions = _mentions(r"\b(terrell(?:\.[A-Za-z_]\w*)+)")
    assert len(mentions) > 50
    missing = [f"{where}: {name}" for where, name in mentions if not _exists(name)]
    assert not missing, "names in the docs that terrell does not have:\n" + "\n".join(missing)


def test_the_prose_names_python_files_that_exist():
    # tools/golden_hashes.py, tests/viewer/test_server_abuse.py; render/loop.py inside src/terrell
    mentions = _mentions(r"(?<![\w/.-])((?:[\w.-]+/)+[\w.-]+\.py)\b")
    assert len(mentions) > 30
    missing = [
        f"{where}: {path}"
        for where, path in mentions
        if not any((base / path).exists() for base in (ROOT, ROOT / "src" / "terrell"))
    ]
    assert not missing, "files the docs name that are not there:\n" + "\n".join(missing)
