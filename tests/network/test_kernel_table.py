"""The kernels' table (the docstring of :mod:`cerebtorch.network.kernels`) is true: every kernel
it names exists, every compiled entry point of a kernel module is in it, and every test it names
exists, so a twin cannot lose the test that holds it to its reference without this failing."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import cerebtorch.network.kernels as kernels

ROOT = Path(__file__).resolve().parents[2]
ENTRY = re.compile(r"^- (?P<kernels>(?:``[\w.]+``(?:, )?)+): .*?;\n  ``(?P<test>tests/[\w/]+\.py)::(?P<name>\w+)``",
                   re.M | re.S)


def _table() -> list[tuple[list[str], str, str]]:
    rows = [([k.strip("`") for k in m["kernels"].split(", ")], m["test"], m["name"])
            for m in ENTRY.finditer(kernels.__doc__)]
    assert len(rows) >= 10
    return rows


def _compiled_entry_points() -> set[str]:
    """``module.function`` of every public function in a kernel module that runs a compiled
    kernel through the runtime's ``pick``."""
    found = set()
    for path in Path(kernels.__file__).parent.glob("*.py"):
        if path.stem in ("__init__", "runtime"):
            continue
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and not node.name.startswith("_") and any(
                    isinstance(n, ast.Call) and getattr(n.func, "id", None) == "pick" for n in ast.walk(node)):
                found.add(f"{path.stem}.{node.name}")
    return found


def test_every_kernel_named_exists_and_every_compiled_entry_point_is_named():
    named = set()
    for names, _, _ in _table():
        for name in names:
            module, function = name.split(".")
            assert callable(getattr(getattr(kernels, module), function, None)), name
            named.add(name)
    missing = _compiled_entry_points() - named
    assert not missing, f"kernels without a row in cerebtorch/network/kernels/__init__.py: {sorted(missing)}"


def test_every_test_named_exists():
    for names, test, function in _table():
        tree = ast.parse((ROOT / test).read_text())
        defined = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert function in defined, f"{names}: {test}::{function} does not exist"
