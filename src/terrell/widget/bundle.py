"""The notebook widget's ES module: the viewer's own modules (``terrell/viewer/static``), bundled with
the widget's (``widget.js``) into one module, made from the package's files when first asked for.

A notebook shows a widget from one ES module given as text (anywidget's ``_esm``); it cannot fetch the
viewer's files by relative URLs, as the page does, in JupyterLab, Notebook 7 or VS Code alike (nothing
serves them there, and nothing may come from the internet). So the module graph is inlined: each
module imported by ``./name.js`` becomes a function scope, run once in import order, that takes its
imports from the modules before it and returns its exports. The viewer's files are read as they are;
nothing is copied or edited by hand.

Two modules are made, not read: ``options.js`` (:func:`terrell.viewer.payloads.options_script`, as the
page's server makes it) and ``shaders.js`` (``export const SHADERS = {name: text}``, the shader folder).

The module forms understood are those the viewer writes: ``import { a, b as c } from "./m.js";``,
``export`` before ``function``, ``async function``, ``class`` or ``const``, and ``export { a, b };``.
Any other ``import`` or ``export`` line (a default import, ``export let``, a dynamic ``import()``) is
refused with :class:`BundleError`, so that a new form in the viewer fails the widget's tests rather
than the widget in a notebook. The entry module (the widget's) stays at the top level of the bundle,
its exports the bundle's; names it declares at its top level are seen by every inlined module (the
widget's ``fetch``, through which the viewer's modules read their files).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping
from functools import cache
from pathlib import Path

from terrell.viewer.payloads import options_script
from terrell.viewer.site import STATIC_DIR

__all__ = ["BundleError", "bundle", "widget_module", "WIDGET_JS", "SHADER_DIR"]

#: The widget's own module: the view of one widget in a notebook.
WIDGET_JS = Path(__file__).parent / "widget.js"

#: The viewer's shaders, sent inside the bundle as ``shaders.js``.
SHADER_DIR = STATIC_DIR / "shaders"

#: ``import { names } from "./file.js";`` (the names may span lines).
_IMPORT = re.compile(r'^import\s*\{([^}]*)\}\s*from\s*"\./([\w.-]+\.js)"\s*;[ \t]*$', re.M)
#: ``export`` before a declaration of one name.
_EXPORT_DECLARATION = re.compile(r"^export\s+((?:async\s+)?function\*?\s+|class\s+|const\s+)([A-Za-z_$][\w$]*)", re.M)
#: ``export { names };``
_EXPORT_LIST = re.compile(r"^export\s*\{([^}]*)\}\s*;[ \t]*$", re.M)
#: What is left of an import or export the forms above do not cover.
_UNKNOWN = re.compile(r"^(?:import|export)\b.*$|\bimport\s*\(", re.M)
#: The entry's default export (kept: the bundle's own).
_EXPORT_DEFAULT = re.compile(r"^export\s+default\b", re.M)


class BundleError(ValueError):
    """A module the bundler cannot inline (a form of import or export it does not know, a cycle, a
    missing file)."""


def _names(text: str) -> list[tuple[str, str]]:
    """``a, b as c`` → [(a, a), (b, c)]: (name in the module, local name)."""
    pairs = []
    for part in text.split(","):
        words = part.split()
        if not words:
            continue
        if len(words) == 1:
            pairs.append((words[0], words[0]))
        elif len(words) == 3 and words[1] == "as":
            pairs.append((words[0], words[2]))
        else:
            raise BundleError(f"cannot read the import or export list {{{text.strip()}}}")
    return pairs


def _variable(name: str) -> str:
    """The bundle's variable holding module ``name``'s exports."""
    return "__terrell_" + re.sub(r"[^\w$]", "_", name)


def _imports(text: str, source: str) -> tuple[str, list[str]]:
    """The module's text with its imports as destructurings of the modules' variables, and the
    modules it imports, in order."""
    needed: list[str] = []

    def replace(match: re.Match) -> str:
        module = match.group(2)
        needed.append(module)
        pairs = ", ".join(name if name == local else f"{name}: {local}" for name, local in _names(match.group(1)))
        return f"const {{ {pairs} }} = {_variable(module)};"

    return _IMPORT.sub(replace, text), needed


def _exports(text: str, source: str) -> tuple[str, list[tuple[str, str]]]:
    """The module's text without ``export`` keywords, and its exports (local name, exported name)."""
    exported: list[tuple[str, str]] = []

    def declaration(match: re.Match) -> str:
        exported.append((match.group(2), match.group(2)))
        return match.group(1) + match.group(2)

    def listed(match: re.Match) -> str:
        exported.extend(_names(match.group(1)))
        return ""

    text = _EXPORT_DECLARATION.sub(declaration, text)
    return _EXPORT_LIST.sub(listed, text), exported


def _check(text: str, source: str, entry: bool) -> None:
    for match in _UNKNOWN.finditer(text):
        if entry and _EXPORT_DEFAULT.match(match.group(0)):
            continue
        line = text.count("\n", 0, match.start()) + 1
        raise BundleError(f"{source}:{line}: the widget's bundler cannot inline {match.group(0).strip()!r}")


def bundle(entry: str, read: Callable[[str], str], entry_name: str = "entry.js") -> str:
    """One ES module of ``entry``'s text and every module it imports, read by ``read("name.js")``.

    Raises
    ------
    BundleError
        For an import or export form the bundler does not know, an import cycle or an unreadable module.
    """
    order: list[str] = []
    bodies: dict[str, str] = {}
    visiting: list[str] = []

    def visit(name: str) -> None:
        if name in bodies:
            return
        if name in visiting:
            raise BundleError(f"import cycle: {' → '.join([*visiting, name])}")
        visiting.append(name)
        try:
            text = read(name)
        except (OSError, KeyError) as exc:
            raise BundleError(
                f"{visiting[-2] if len(visiting) > 1 else entry_name} imports ./{name}, which cannot be read ({exc})"
            ) from None
        text, needed = _imports(text, name)
        text, exported = _exports(text, name)
        _check(text, name, entry=False)
        for module in needed:
            visit(module)
        returned = ", ".join(local if local == name_ else f"{name_}: {local}" for local, name_ in exported)
        bodies[name] = (
            f"// ---- {name}\nconst {_variable(name)} = (() => {{\n{text}\nreturn {{ {returned} }};\n}})();\n"
        )
        order.append(name)
        visiting.pop()

    text, needed = _imports(entry, entry_name)
    _check(text, entry_name, entry=True)
    visiting.append(entry_name)
    for module in needed:
        visit(module)
    header = "// terrell's notebook widget: the viewer's modules inlined (terrell.widget.bundle).\n"
    return header + "".join(bodies[name] for name in order) + f"// ---- {entry_name}\n" + text


def _shaders_script(folder: Path = SHADER_DIR) -> str:
    """``shaders.js``: every shader of the viewer's folder by file name."""
    shaders = {file.name: file.read_text(encoding="utf-8") for file in sorted(folder.glob("*.glsl"))}
    return f"export const SHADERS = {json.dumps(shaders, ensure_ascii=False)};\n"


def _static_reader(static_dir: Path, made: Mapping[str, Callable[[], str]]) -> Callable[[str], str]:
    def read(name: str) -> str:
        if name in made:
            return made[name]()
        return (static_dir / name).read_text(encoding="utf-8")

    return read


@cache
def widget_module() -> str:
    """The widget's ES module (module docstring), made once a process."""
    made = {"options.js": lambda: options_script().decode("utf-8"), "shaders.js": _shaders_script}
    return bundle(WIDGET_JS.read_text(encoding="utf-8"), _static_reader(STATIC_DIR, made), entry_name="widget.js")
