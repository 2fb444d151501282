"""A misspelt or unknown key inside a plug-in's ``init_args``, as one line that helps.

jsonargparse says ``Problem with given class_path 'pkg.Params': Option 'learnin_rate' is not
accepted`` (and, for an unknown key beside ``class_path``, names the *default* class and
``'class_path'``). :func:`plugin_hint` turns that into: the option key, the class, the closest
field ("did you mean"), the fields it has, and how to list them with their docs
(``cerebtorch fit --<key>.help CLASS``).
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import importlib
import inspect
import json
import re

_PROBLEM = re.compile(r"Problem with given class_path '([\w.]+)': Option '(\w+)' is not accepted")
_KEY = re.compile(r'Parser key "([^"]+)"')
_NOT_SUBCLASS = re.compile(r"Import path (\S+) does not correspond to a subclass of (\w+)")
_GIVEN_JSON = re.compile(r"Expected a path but (\{.*?\}) either not accessible")
_GIVEN_REPR = re.compile(r"Given value: (\{.*?\})(?: |$)")
PLUGIN_KEYS = ("class_path", "init_args", "dict_kwargs", "prior_init_args")
"""what a plug-in's mapping may hold beside its fields' ``init_args``"""


def class_fields(path: str) -> list[str] | None:
    """The fields a plug-in class accepts (a dataclass's fields, else ``__init__``'s keywords)."""
    module, _, name = path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        return None
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init]
    try:
        params = inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):
        return None
    return [n for n, p in params.items() if n != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def _given(text: str) -> dict | None:
    for pattern, parse in ((_GIVEN_JSON, json.loads), (_GIVEN_REPR, ast.literal_eval)):
        m = pattern.search(text)
        if m:
            try:
                value = parse(m.group(1))
            except (ValueError, SyntaxError):
                continue
            if isinstance(value, dict):
                return value
    return None


def plugin_hint(text: str) -> str | None:
    """One line for jsonargparse's error ``text`` about a plug-in's keys (or a ``class_path`` of
    the wrong base), or None if it is not one."""
    wrong = _NOT_SUBCLASS.search(text)
    if wrong:
        k = _KEY.search(text)
        key = k.group(1) if k else "class_path"
        return f"{key}: class_path {wrong.group(1)!r} is not a {wrong.group(2)} class (it must name a subclass of {wrong.group(2)})"
    m = _PROBLEM.search(text)
    if not m:
        return None
    path, option = m.groups()
    k = _KEY.search(text)
    key = k.group(1) if k else "the plug-in"
    given = _given(text)
    if option == "class_path" and given is not None and "class_path" in given:
        extra = sorted(set(given) - set(PLUGIN_KEYS))
        if extra:
            return (f"{key}: unknown key(s) {', '.join(map(repr, extra))} beside class_path "
                    f"{given['class_path']!r} (a plug-in is {{class_path: ..., init_args: {{...}}}}: its fields go "
                    "under init_args)")
        path = str(given["class_path"])
    fields = class_fields(path)
    name = path.rsplit(".", 1)[-1]
    listing = f"cerebtorch fit --{key}.help {path} lists them with their docs"
    if fields is None:
        return f"{key}: {name} does not accept {option!r} ({listing})"
    close = difflib.get_close_matches(option, fields, n=1, cutoff=0.6)
    mean = f" (did you mean {close[0]!r}?)" if close else ""
    shown = ", ".join(fields) if len(fields) <= 12 else ", ".join(fields[:12]) + f", ... ({len(fields)} in all)"
    return f"{key}: {name} has no field {option!r}{mean}; its fields: {shown}; {listing}"
