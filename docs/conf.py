"""Sphinx configuration: the pages of docs/ (MyST markdown) and an API reference generated from
the package's docstrings (autodoc with napoleon, equations through MathJax).

Build (README, "Documentation"): ``python -m sphinx -b html -W --keep-going docs docs/_build/html``.
With ``-W`` every warning fails the build. Every cross-reference to cerebtorch's own objects must
resolve (``nitpicky``): a short name (``:class:`ThrowingConfig```) resolves where exactly one of
the package's objects has it, as Sphinx's own ``.name`` search does, and warns where none or
several do; references to other libraries' objects (torch, numpy, the standard library: no
inventory of theirs is fetched) are shown as plain text.

Napoleon reads the Google-style sections (``Args:``, ``Returns:``) of functions and classes only:
a field's docstring here is prose ("what it is: how it is used"), which napoleon would take for
``type: description``; its ``|x|`` is a magnitude. A docstring's indented block of commands after a paragraph
(``python -m ...``, ``cerebtorch ...``) is shown as a literal block, as it reads in the source.
"""

from __future__ import annotations

import builtins
import importlib
import pkgutil
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

import cerebtorch  # noqa: E402
from sphinx.ext import napoleon  # noqa: E402
from sphinx.ext.napoleon.docstring import GoogleDocstring  # noqa: E402
from sphinx.util.nodes import make_refnode  # noqa: E402

project = "cerebtorch"
release = version = cerebtorch.__version__
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "figures"]
html_theme = "alabaster"
html_static_path: list[str] = []

nitpicky = True
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
autodoc_typehints = "none"            # the signatures are in the docstrings' words; no annotation noise
autodoc_inherit_docstrings = False    # an override without a docstring does not show torch's or Lightning's
napoleon_google_docstring = True
napoleon_numpy_docstring = False
myst_heading_anchors = 4
suppress_warnings = ["myst.header"]   # pages may start below level 1 (README-style sections)

EXTERNAL = {"torch", "np", "numpy", "numba", "typing", "collections", "abc", "enum", "dataclasses", "pathlib",
            "types", "pytorch_lightning", "lightning", "jsonargparse", "yaml", "pandas", "matplotlib", "scipy",
            "argparse", "contextlib", "functools", "logging", "threading", "subprocess", "os", "io", "json",
            "llvmlite", "tensorboard", "optuna", "ray", "lightning_fabric", "Ellipsis", "NoneType", "optional",
            "callable"}
"""first names of reference targets that belong to other libraries"""


def _resolve(app, env, node, contnode):
    """A Python reference that Sphinx did not resolve: to a unique cerebtorch object by its short
    name (a link), to another library's object or a builtin (plain text), else a warning."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    first = target.split(".")[0]
    if first in EXTERNAL or hasattr(builtins, first) or first in ("Tensor", "ndarray", "NamedTuple", "Any",
                                                                   "Callable", "Protocol", "ClassVar", "Literal"):
        return contnode
    domain = env.get_domain("py")
    roles = domain.objtypes_for_role(node["reftype"]) or []
    found = [(name, entry) for name, entry in domain.objects.items()
             if name.startswith("cerebtorch.") and (name == target or name.endswith("." + target))
             and entry.objtype in roles and not entry.aliased]
    if len(found) > 1:                    # one object documented where it is defined and where re-exported
        found = [(name, entry) for name, entry in found if _defined_there(name)] or found
    if len(found) != 1:
        return None
    name, entry = found[0]
    return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name)


def _defined_there(name: str) -> bool:
    """True when the object ``name`` (module.attr or module.Class.attr) is defined in that module."""
    parts = name.split(".")
    for split in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        for attr in parts[split:]:
            obj = getattr(obj, attr, None)
        owner = getattr(obj, "__module__", None)
        return owner is None or owner == ".".join(parts[:split])
    return False


COMMAND = re.compile(r"^\s+(python|cerebtorch|bash|\.venv/bin/)\S*\s")


def _commands_as_literal(app, what, name, obj, options, lines):
    """An indented block of command lines after a paragraph becomes a literal block."""
    for i in range(len(lines) - 1, 0, -1):
        if COMMAND.match(lines[i]) and not lines[i - 1].strip() and i >= 2 and lines[i - 2].strip() \
                and not lines[i - 2].rstrip().endswith("::") and not COMMAND.match(lines[i - 2]):
            lines[i - 1:i - 1] = ["", "::"]


CODE_SPAN = re.compile(r"(``.*?``|`[^`]*`)")


def _napoleon_for_callables(app, what, name, obj, options, lines):
    """Napoleon's Google-style parsing, for every docstring but a field's or a module constant's,
    whose prose writes a magnitude as ``|x|`` (outside code and roles, not an rst substitution)."""
    if what in ("attribute", "data", "property"):
        lines[:] = ["".join(part if CODE_SPAN.fullmatch(part) else part.replace("|", "\\|")
                            for part in CODE_SPAN.split(line)) for line in lines]
        return
    lines[:] = GoogleDocstring(lines, app.config, app, what, name, obj, options).lines()


def _write_api_pages(app) -> None:
    """One page per module of the package under ``api/`` (generated, not kept in git), and an
    index by subpackage, so that a new module is documented without an edit here."""
    api = DOCS / "api"
    api.mkdir(exist_ok=True)
    names = sorted(m.name for m in pkgutil.walk_packages(cerebtorch.__path__, "cerebtorch.")
                   if not m.name.endswith(".__main__"))     # the console entry point runs on import
    by_package: dict[str, list[str]] = {}
    for name in ["cerebtorch"] + names:
        package = name.split(".")[1] if name.count(".") else "cerebtorch"
        by_package.setdefault(package, []).append(name)
        page = f"{name}\n{'=' * len(name)}\n\n.. automodule:: {name}\n"
        path = api / f"{name}.rst"
        if not path.exists() or path.read_text() != page:
            path.write_text(page)
    lines = ["API reference", "=============", "",
             "Every module of the package, by layer (README, \"Layout\"); the docstrings are the reference.", ""]
    for package, modules in by_package.items():
        lines += [package, "-" * len(package), "", ".. toctree::", "   :maxdepth: 1", ""]
        lines += [f"   {m}" for m in modules] + [""]
    index = "\n".join(lines)
    if not (api / "index.rst").exists() or (api / "index.rst").read_text() != index:
        (api / "index.rst").write_text(index)
    for stale in api.glob("cerebtorch*.rst"):
        if stale.stem not in by_package.get(stale.stem.split(".")[1] if stale.stem.count(".") else "cerebtorch", []):
            stale.unlink()


def setup(app):
    app.connect("builder-inited", _write_api_pages)
    app.connect("missing-reference", _resolve)
    for listener in list(app.events.listeners["autodoc-process-docstring"]):
        if listener.handler is napoleon._process_docstring:      # replaced by the one below
            app.disconnect(listener.id)
    app.connect("autodoc-process-docstring", _commands_as_literal, priority=400)
    app.connect("autodoc-process-docstring", _napoleon_for_callables)
