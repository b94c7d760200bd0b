"""The docs' example notebook pages (docs/notebook_pages.py, run by docs/conf.py on each build)."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
NOTEBOOKS = sorted((DOCS / "examples").glob("*.ipynb"))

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
