"""The house is one-way: no module imports a layer above its own, training and analysis never
import each other, and no two modules import each other (directly or round a longer cycle).

Layers, low to high (docs/extending.md): the base (validation, plugins); physics and network;
learners; task; runfiles; training, analysis, studies and bench; commands. Every import counts,
also one inside a function, since a lazy import is still a dependency.

Inside the network, the compiled kernels (``cerebtorch.network.kernels``) import only numpy,
numba, the standard library and each other, and the model's definitions reach them only through
``cerebtorch.network.backend``: nothing else imports the kernels but the benchmarks, which build
their own kernels on the same runtime.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "cerebtorch"

LAYERS = {
    "validation": 0, "plugins": 0, "cli_args": 0,
    "physics": 1, "network": 1,
    "learners": 2,
    "task": 3,
    "runfiles": 4, "testing": 4,
    "training": 5, "analysis": 5, "studies": 5, "bench": 5,
    "commands": 6, "__main__": 6,
    "__init__": 0,       # the package itself: its version, nothing else
}
NEVER = {("training", "analysis"), ("analysis", "training")}


def modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports(path: Path, name: str) -> set[str]:
    """cerebtorch modules ``path`` imports (``from x import y`` counts y when it is a module)."""
    known = modules()
    out = set()
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("cerebtorch")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if not base.startswith("cerebtorch"):
                continue
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known}
    return {m for m in out if m in known and m != name}


def layer_of(module: str) -> tuple[str, int]:
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else "__init__"
    return top, LAYERS[top]


def test_every_package_has_a_layer():
    assert {layer_of(m)[0] for m in modules()} <= set(LAYERS)


def test_no_module_imports_a_higher_layer():
    bad = []
    for name, path in modules().items():
        top, level = layer_of(name)
        for target in imports(path, name):
            t_top, t_level = layer_of(target)
            if t_level > level or (top, t_top) in NEVER:
                bad.append(f"{name} ({top}) imports {target} ({t_top})")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    graph = {name: imports(path, name) for name, path in modules().items()}
    # a package's __init__ re-exporting its own modules is not a cycle of concepts
    graph = {m: {t for t in ts if not (m.startswith(t + ".") or t.startswith(m + "."))} for m, ts in graph.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


KERNELS = "cerebtorch.network.kernels"
KERNEL_DEPENDENCIES = {"numpy", "numba", "llvmlite"}
"""what a kernel module may import beyond the standard library and its own package"""


def top_level_imports(path: Path) -> set[str]:
    """Every module ``path`` imports, absolute, by its top-level name (``numpy``, ``cerebtorch``...)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out


def test_kernels_import_only_numpy_numba_and_their_own_package():
    bad = []
    for name, path in modules().items():
        if not (name == KERNELS or name.startswith(KERNELS + ".")):
            continue
        for top in top_level_imports(path) - KERNEL_DEPENDENCIES - set(sys.stdlib_module_names) - {"cerebtorch"}:
            bad.append(f"{name} imports {top}")
        bad += [f"{name} imports {t}" for t in imports(path, name) if not t.startswith(KERNELS)]
    assert not bad, "\n".join(bad)


def test_only_the_backend_opens_the_door_to_the_kernels():
    """The definitions (and every layer above) never import a kernel module except through
    ``cerebtorch.network.backend.kernels()``; the benchmarks may, for their own kernels."""
    bad = []
    for name, path in modules().items():
        if name.startswith(KERNELS) or name == "cerebtorch.network.backend" or layer_of(name)[0] == "bench":
            continue
        bad += [f"{name} imports {t}" for t in imports(path, name) if t.startswith(KERNELS)]
    assert not bad, "\n".join(bad)


def test_no_module_is_over_300_lines():
    """A module a reader takes in at one sitting: none of the package's is over 300 lines
    (split it by concept, as network/ and network/kernels/ are)."""
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 300}
    assert not long, long
