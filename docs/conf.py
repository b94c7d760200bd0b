"""Sphinx configuration of terrell's documentation (``make docs``: ``docs/_build/html``, -W -n).

The user guide, the design document, the benchmarks, the changelog and the contributing notes are
MyST Markdown; the API reference is generated from the numpydoc docstrings of every name in the
``__all__`` of the public modules (:data:`PUBLIC_MODULES`): one page per module, written here on each
build into ``docs/api/`` (git-ignored), and one autosummary stub per name. The gallery shows the
pre-rendered images of ``docs/images`` (made by ``docs/make_*.py``); the build renders nothing. The
example notebooks of ``docs/examples`` are pages too, written here on each build as MyST from their
cells (``docs/notebook_pages.py``; git-ignored beside them), with no notebook extension and no kernel.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT / "src"))

import terrell  # noqa: E402

sys.path.insert(0, str(DOCS))
from notebook_pages import write_notebook_pages  # noqa: E402

project = "terrell"
author = "terrell developers"
copyright = "terrell developers"  # noqa: A001 (Sphinx's name)
release = version = terrell.__version__

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

# Docstrings write |β| for a magnitude; reST would read it as a substitution.
rst_prolog = "\n".join(f".. |{s}| replace:: \\|{s}\\|" for s in ("β", "η", "v", "x", "t", "q", "beta", "y", "k"))

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "images/NOTICE.md"]
templates_path = ["_templates"]

# Every cross-reference must resolve (-n). The build is offline (no intersphinx inventories are
# fetched), so references to Python's, numpy's and other libraries' own objects cannot resolve and
# are ignored by name below; terrell's own must all resolve.
nitpicky = True
nitpick_ignore_regex = [
    (
        r"py:.*",
        r"(numpy|np|numba|cv2|distributed|dask|tifffile|OpenEXR|pathlib|os|collections|typing|"
        r"collections\.abc|concurrent\.futures|threading|http\.server|socketserver|dataclasses|enum|"
        r"warnings|io|types|webbrowser)(\..+)?",
    ),
    (
        r"py:(class|exc|obj|func|data)",
        r"(int|float|str|bytes|bool|tuple|list|dict|set|frozenset|object|"
        r"type|None|True|False|Exception|ValueError|TypeError|OSError|RuntimeError|KeyError|IndexError|"
        r"FileNotFoundError|UserWarning|Warning|NotImplementedError|MemoryError|KeyboardInterrupt|"
        r"ArithmeticError|callable|iterable|array-like|array_like|sequence|optional|path-like|"
        r"ndarray|Path|Iterable|Iterator|Sequence|Mapping|Callable|Any)",
    ),
]
nitpick_ignore: list[tuple[str, str]] = []

# -- MyST ----------------------------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 4
suppress_warnings = ["myst.strikethrough"]

# -- autodoc, autosummary, numpydoc --------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_typehints = "none"  # the numpydoc sections give the types; signatures stay readable
autodoc_member_order = "bysource"
autodoc_default_options = {"inherited-members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

#: The public modules: the API reference documents every name in each one's ``__all__``.
PUBLIC_MODULES = [
    "terrell",
    "terrell.physics",
    "terrell.colour",
    "terrell.projections",
    "terrell.sampling",
    "terrell.io",
    "terrell.plan",
    "terrell.sky",
    "terrell.stitch",
    "terrell.sources",
    "terrell.render",
    "terrell.film",
    "terrell.viewer",
    "terrell.options",
    "terrell.constants",
    "terrell.errors",
    "terrell.jit",
]
try:  # the notebook widget, where it is installed (the notebook extra)
    importlib.import_module("terrell.widget")
except ImportError:
    pass
else:
    PUBLIC_MODULES.append("terrell.widget")


#: The documented full name of each public object, by its name and id: ``terrell.View`` is documented
#: once, as ``terrell.render.View`` (the public module it is defined under), and every other public
#: module that re-exports it lists it with a link there.
DOCUMENTED: dict[tuple[str, int], str] = {}

#: terrell's other modules: the API pages link them (``api/modules``: each one's docstring), so that
#: docstrings may name the module a helper lives in.
INTERNAL_MODULES: list[str] = []
INDEXED_MODULES: set[str] = set()


def _home(obj: object, public: str, name: str) -> str:
    """The public module a class or function is documented under: the longest one that holds its
    defining module and exports it (``terrell.render.renderer.View`` → ``terrell.render``)."""
    defined = getattr(obj, "__module__", None) or ""
    if not (inspect.isclass(obj) or inspect.isroutine(obj)) or not defined.startswith("terrell"):
        return public
    best = None
    for candidate in PUBLIC_MODULES:
        if (defined == candidate or defined.startswith(candidate + ".")) and name in importlib.import_module(
            candidate
        ).__all__:
            if best is None or len(candidate) > len(best):
                best = candidate
    return best or public


def _write_api_pages() -> None:
    """Write ``docs/api/<module>.rst`` for each public module and ``docs/api/modules.rst``.

    A module's page has its docstring, an autosummary (with a stub page each) of the names it is the
    home of, and a table of the names it re-exports, linked to their home.
    """
    out = DOCS / "api"
    out.mkdir(exist_ok=True)
    pages: dict[str, str] = {}
    for public in PUBLIC_MODULES:
        module = importlib.import_module(public)
        own, elsewhere = [], []
        for name in module.__all__:
            obj = getattr(module, name)
            home = _home(obj, public, name)
            if home == public:
                own.append(name)
                DOCUMENTED.setdefault((name, id(obj)), f"{public}.{name}")
            else:
                shown = home[len(public) + 1 :] if home.startswith(public + ".") else home
                elsewhere.append(f"{shown}.{name}")
        title = f"``{public}``"
        lines = [
            title,
            "=" * len(title),
            "",
            f".. automodule:: {public}",
            "   :no-members:",
            "",
            f".. currentmodule:: {public}",
            "",
        ]
        if own:
            lines += [".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
            lines += [f"   {n}" for n in own] + [""]
        if elsewhere:
            heading = "Defined in the modules below, and importable from here too"
            lines += [heading, "-" * len(heading), "", ".. autosummary::", "   :nosignatures:", ""]
            lines += [f"   ~{n}" for n in elsewhere] + [""]
        pages[f"{public}.rst"] = "\n".join(lines)
    title = "API reference"
    index = [
        title,
        "=" * len(title),
        "",
        "Every name in the ``__all__`` of terrell's public modules, from its numpydoc docstring. The "
        "top-level package re-exports the names most scripts need; each subpackage holds one topic "
        "(design §8 lists the floors they sit on). A name is documented once, under the public module "
        "it is defined in; the others that export it link there.",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
    ]
    index += [f"   {public}" for public in PUBLIC_MODULES] + ["   modules", ""]
    pages["index.rst"] = "\n".join(index)
    for info in sorted(pkgutil.walk_packages(terrell.__path__, "terrell."), key=lambda i: i.name):
        if info.name in PUBLIC_MODULES or info.name.endswith("__main__") or info.name.startswith("terrell.widget"):
            continue
        INTERNAL_MODULES.append(info.name)
    title = "Modules"
    lines = [
        title,
        "=" * len(title),
        "",
        "Where each part of terrell lives: the docstring of every module that the public modules "
        "build on (their public names are documented on the pages of the public modules, which "
        "import them). Docstrings that name a helper of one of these modules link here.",
        "",
    ]
    for name in INTERNAL_MODULES:
        parent, _, leaf = name.rpartition(".")
        # terrell.colour.cmf is a module and a function of terrell.colour: the function keeps the name.
        collides = parent in PUBLIC_MODULES and leaf in importlib.import_module(parent).__all__
        lines += [f".. automodule:: {name}", "   :no-members:"] + (["   :no-index:"] if collides else []) + [""]
        if not collides:
            INDEXED_MODULES.add(name)
    pages["modules.rst"] = "\n".join(lines)
    for filename, text in pages.items():
        path = out / filename
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


_write_api_pages()
write_notebook_pages()


def _lookup(path: str):
    """``(module name, attribute names, object)`` for a dotted path into terrell, or None."""
    if not path.startswith("terrell"):
        return None
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        modname = ".".join(parts[:cut])
        try:
            obj = importlib.import_module(modname)
        except ImportError:
            continue
        rest = parts[cut:]
        for i, attr in enumerate(rest):
            try:
                obj = inspect.getattr_static(obj, attr)
            except AttributeError:
                # an instance attribute (a dataclass field, one set in __init__) of the class before it
                if i == len(rest) - 1 and inspect.isclass(obj) and _has_instance_attribute(obj, attr):
                    return modname, rest, None
                return None
        return modname, rest, obj
    return None


def _has_instance_attribute(cls: type, attr: str) -> bool:
    if attr in getattr(cls, "__annotations__", {}) or attr in getattr(cls, "__slots__", ()):
        return True
    try:
        # set in a method: self.x = ... or, annotated, self.x: T = ...
        return re.search(rf"\bself\.{attr}\s*(:|=(?!=))", inspect.getsource(cls)) is not None
    except (OSError, TypeError):
        return False


def _documented_module(modname: str) -> str | None:
    while modname not in PUBLIC_MODULES and modname not in INDEXED_MODULES:
        modname = modname.rpartition(".")[0]
        if not modname:
            return None
    return modname


def _resolve_missing(app, env, node, contnode):
    """Resolve a reference to a terrell object by what it is, not by the name it was written with.

    A docstring may name an object by its defining module (``terrell.sampling.panorama.Panorama``),
    by a re-export (``terrell.Panorama``) or relative to the module its docstring is in
    (``TEXEL_FORMATS`` in ``terrell.sampling.mipmap``). The name must exist (a typo still warns);
    it links to where the object is documented, or, for a module's helper with no page of its own,
    to its module's entry.
    """
    if node.get("refdomain") != "py":
        return None
    return _resolve(app, env, node, contnode)


def _resolve(app, env, node, contnode):
    target = node["reftarget"].lstrip(".~")
    contexts = [""]
    source = node.source or ""
    if "docstring of " in source:
        owner = source.rpartition("docstring of ")[2].split(":")[0]
        parts = owner.split(".")
        contexts += [".".join(parts[:cut]) + "." for cut in range(len(parts) - 1, 0, -1)]
    for key in ("py:class", "py:module"):
        if node.get(key):
            contexts.append(node[key] + ".")
    if node.get("py:module") and node.get("py:class"):
        contexts.append(f"{node['py:module']}.{node['py:class']}.")
    if node.get("py:module"):
        here = node["py:module"] + "."
        contexts += [m[: m.rindex(".") + 1] for m in INTERNAL_MODULES if m.startswith(here)]
        contexts += [m + "." for m in INTERNAL_MODULES if m.startswith(here)]
    extra = []
    for prefix in contexts:  # the defining module of the class or function a docstring is in
        found = _lookup(prefix.rstrip("."))
        if found and (inspect.isclass(found[2]) or inspect.isroutine(found[2])):
            defining = getattr(found[2], "__module__", None)
            if isinstance(defining, str):
                extra.append(defining + ".")
    contexts += extra
    domain = env.get_domain("py")
    for prefix in dict.fromkeys(contexts):
        found = _lookup(prefix + target)
        if found is None:
            continue
        for kind, name in _targets(*found):
            resolved = domain.resolve_xref(env, node["refdoc"], app.builder, kind, name, node, contnode)
            if resolved is not None:
                return resolved
    return None


def _targets(modname: str, rest: list[str], obj: object):
    """Where a found object may be documented, best first: its own page, its owner's, its module's."""
    if rest:
        name = DOCUMENTED.get((rest[0], id(_lookup(f"{modname}.{rest[0]}")[2])))
        if name is not None:
            yield "obj", ".".join([name, *rest[1:]])
            yield "obj", name
    defining = getattr(obj, "__module__", None) if (inspect.isclass(obj) or inspect.isroutine(obj)) else None
    for candidate in (defining, modname):
        if isinstance(candidate, str) and (documented := _documented_module(candidate)):
            yield "mod", documented


def _attribute_docs() -> dict[tuple[str, int], str]:
    """The ``#:`` comments of terrell's module-level data, by their name and the id of the object.

    A name re-exported by a package (``terrell.colour.D65_WHITE_XY``) has its comment in the module
    that defines it; autodoc looks only in the package, so it would show the value's type's docstring.
    """
    from sphinx.pycode import ModuleAnalyzer

    docs: dict[tuple[str, int], str] = {}
    for info in pkgutil.walk_packages(terrell.__path__, "terrell."):
        if info.name.endswith("__main__"):
            continue
        try:
            module = importlib.import_module(info.name)
            attr_docs = ModuleAnalyzer.for_module(info.name).find_attr_docs()
        except Exception:  # noqa: BLE001 (a module the docs need not read)
            continue
        for (scope, attr), lines in attr_docs.items():
            if scope == "" and hasattr(module, attr):
                docs.setdefault((attr, id(getattr(module, attr))), "\n".join(lines))
    return docs


# Read once here, before parallel readers fork, not once in each.
_ATTR_DOCS: dict[tuple[str, int], str] = _attribute_docs()


def _process_docstring(app, what, name, obj, options, lines):
    """A module-level name's own ``#:`` comment, never its value's type's docstring."""
    if what not in ("data", "attribute") or inspect.isclass(obj) or inspect.isroutine(obj):
        return
    own = _ATTR_DOCS.get((name.rpartition(".")[2], id(obj)))
    if own is not None:
        lines[:] = own.splitlines()
        return
    squeeze = "".join("\n".join(lines).split())
    if squeeze and squeeze in "".join((inspect.getdoc(type(obj)) or "").split()):
        lines[:] = []  # the value's type's docstring, not the name's


def setup(app):
    # numpydoc parses docstrings at priority 500; the data's own comment must be in place before.
    app.connect("autodoc-process-docstring", _process_docstring, priority=100)
    app.connect("missing-reference", _resolve_missing)


# -- HTML ----------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"terrell {release}"
html_static_path: list[str] = []
html_theme_options = {
    "navigation_with_keys": False,
    "collapse_navigation": True,  # the API's 300 pages in every page's sidebar cost more than the rest
    "navigation_depth": 2,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_show_sourcelink = False
