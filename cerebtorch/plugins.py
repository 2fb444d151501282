"""Plug-ins: a component is chosen in YAML by the class of its typed config.

Every extension point (learners, plasticity rules, neuron models) has a base *params* dataclass.
A plug-in is one file that defines a frozen subclass of it (its own fields, each with a docstring
and checked in ``__post_init__``) and the component those params build. A config selects it the
way Lightning's CLI selects any class, by ``class_path`` and ``init_args``::

    learner:
      class_path: cerebtorch.learners.gradient.GradientParams
      init_args: {hidden: 32, learning_rate: 0.03}

jsonargparse (which LightningCLI uses) parses this into the params object, checks every key and
type against the dataclass, and lists the fields in ``--help``; :func:`plugin_base` tells it which
base classes accept subclasses. Nothing in the core holds a list of the plug-ins: any importable
subclass works, from the package or from the user's own module.
"""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil

_BASES: list[type] = []


def plugin_base(cls: type) -> type:
    """Class decorator: ``cls`` (a params dataclass) is an extension point whose subclasses a
    config may name by ``class_path``."""
    from jsonargparse import set_parsing_settings

    _BASES.append(cls)
    set_parsing_settings(subclasses_enabled=list(_BASES))
    return cls


def subclasses(base: type) -> list[type]:
    """Every concrete (non-abstract) subclass of ``base`` imported so far, depth first, in
    definition order."""
    out: list[type] = []
    for sub in base.__subclasses__():
        if not getattr(sub, "__abstractmethods__", None) and sub not in out:
            out.append(sub)
        out.extend(s for s in subclasses(sub) if s not in out)
    return out


def import_package(name: str) -> None:
    """Import every module of package ``name`` so that its plug-ins are defined (for discovery)."""
    package = importlib.import_module(name)
    for info in pkgutil.walk_packages(package.__path__, prefix=name + "."):
        importlib.import_module(info.name)


def class_path(cls: type) -> str:
    """The dotted name a config uses for ``cls``."""
    return f"{cls.__module__}.{cls.__qualname__}"


def is_plugin(cls: type) -> bool:
    """True when ``cls`` derives from an extension point of :func:`plugin_base`."""
    return any(issubclass(cls, base) for base in _BASES)


def to_plain(obj):
    """Dataclass tree -> nested dicts and lists of plain values; a plug-in's params become
    ``{"class_path": ..., "init_args": {...}}`` (the form a config names them in)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        return {"class_path": class_path(type(obj)), "init_args": fields} if is_plugin(type(obj)) else fields
    if isinstance(obj, (tuple, list)):
        return [to_plain(x) for x in obj]
    return obj
