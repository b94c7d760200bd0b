"""The example notebooks of ``docs/examples`` as pages of the docs, without a notebook extension.

``docs/conf.py`` calls :func:`write_notebook_pages` on each build: every ``docs/examples/<name>.ipynb``
becomes ``docs/examples/<name>.md`` (git-ignored), a MyST page with the notebook's markdown cells as
they are, its code cells as ``python`` code blocks, the text of any outputs it was saved with, and a
download link to the notebook itself. The notebooks are not run.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent / "examples"


def _source(cell: dict) -> str:
    source = cell.get("source", "")
    return ("".join(source) if isinstance(source, list) else source).strip("\n")


def _fenced(text: str, info: str) -> str:
    """``text`` in a code fence longer than any run of backticks inside it."""
    fence = "`" * max(3, 1 + max((len(run) for run in re.findall(r"`+", text)), default=0))
    return f"{fence}{info}\n{text}\n{fence}"


def _outputs(cell: dict) -> list[str]:
    """The text a code cell printed or returned when the notebook was saved (images are left out)."""
    texts = []
    for output in cell.get("outputs", []):
        if output.get("output_type") == "stream":
            text = output.get("text", "")
        else:
            text = output.get("data", {}).get("text/plain", "")
        text = ("".join(text) if isinstance(text, list) else text).strip("\n")
        if text:
            texts.append(_fenced(text, "text"))
    return texts


def notebook_to_myst(notebook: dict, filename: str) -> str:
    """A notebook (its parsed JSON) as a MyST page, with a download link to ``filename`` beside it.

    The page's title is the notebook's first markdown cell where that opens with a level-1 heading,
    else the file's name; the download link comes right after it.
    """
    cells = [cell for cell in notebook["cells"] if cell["cell_type"] in ("markdown", "code") and _source(cell)]
    download = f"{{download}}`Download the notebook <{filename}>` (it runs in JupyterLab, Notebook 7 or VS Code)."
    blocks = [f"% Generated from {filename} by docs/notebook_pages.py on each build: edit the notebook."]
    if cells and cells[0]["cell_type"] == "markdown" and _source(cells[0]).startswith("# "):
        title, _, rest = _source(cells[0]).partition("\n")
        blocks += [title, download] + ([rest.strip("\n")] if rest.strip() else [])
        cells = cells[1:]
    else:
        blocks += [f"# {Path(filename).stem}", download]
    for cell in cells:
        if cell["cell_type"] == "markdown":
            blocks.append(_source(cell))
        else:
            blocks += [_fenced(_source(cell), "python"), *_outputs(cell)]
    return "\n\n".join(blocks) + "\n"


def write_notebook_pages(examples: Path = EXAMPLES) -> list[Path]:
    """Write the page of each notebook in ``examples`` (only where it changed) and return their paths."""
    pages = []
    for notebook in sorted(examples.glob("*.ipynb")):
        page = notebook.with_suffix(".md")
        text = notebook_to_myst(json.loads(notebook.read_text(encoding="utf-8")), notebook.name)
        if not page.exists() or page.read_text(encoding="utf-8") != text:
            page.write_text(text, encoding="utf-8")
        pages.append(page)
    return pages
