"""``python -m cerebtorch.testing MODULE:CLASS [MODULE:CLASS ...]``: the contract checks on plug-ins.

Each argument names a params class (``mypkg.module:MyParams``, or ``mypkg.module.MyParams``);
its module is imported (the current folder is on the path), its kind found from its base class,
and every check of that kind run. One line per check (``ok``, ``FAIL: why``, ``n/a: why``);
exit 0 when every check holds, 1 when one fails, 2 for an argument that names no plug-in class.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback


def load_class(spec: str) -> type:
    """The class ``spec`` names (``module:Class`` or ``module.Class``); ValueError saying why not."""
    module_name, sep, name = spec.partition(":")
    if not sep:
        module_name, _, name = spec.rpartition(".")
    if not module_name or not name:
        raise ValueError(f"{spec!r}: give MODULE:CLASS, e.g. mypkg.learners:MyParams")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise ValueError(f"{spec!r}: cannot import {module_name} ({e})") from None
    obj = module
    for part in name.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{spec!r}: {module_name} has no {name}")
        obj = getattr(obj, part)
    return obj


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cerebtorch.testing", description=__doc__.split("\n\n")[1],
                                     allow_abbrev=False)
    parser.add_argument("classes", nargs="+", metavar="MODULE:CLASS",
                        help="a LearnerParams, RuleParams or NeuronParams subclass")
    parser.add_argument("--traceback", action="store_true", help="show the traceback of a failed check")
    args = parser.parse_args(argv)
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())               # a plug-in in the current folder imports, as with -m
    from cerebtorch.testing import NotApplicable, checks_for, kind_of

    try:
        classes = [load_class(spec) for spec in args.classes]
        kinds = [kind_of(cls) for cls in classes]
    except (ValueError, TypeError) as e:
        print(f"python -m cerebtorch.testing: {e}", file=sys.stderr)
        return 2
    failed = 0
    for cls, kind in zip(classes, kinds):
        print(f"{cls.__module__}.{cls.__qualname__} ({kind})")
        for name, check in checks_for(cls):
            try:
                check(cls)
            except NotApplicable as e:
                print(f"  n/a   {name}: {e}")
                continue
            except Exception as e:        # a broken plug-in may raise anything: that is the finding
                failed += 1
                why = " ".join(str(e).split()) or type(e).__name__
                print(f"  FAIL  {name}: {type(e).__name__}: {why[:300]}")
                if args.traceback:
                    traceback.print_exc()
                continue
            print(f"  ok    {name}")
    print(f"{'all checks hold' if not failed else f'{failed} check(s) failed'}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
