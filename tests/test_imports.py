"""The module-level import graph of fttestbed: no cycles, no imports upward, no hidden imports.

The graph is built from the source (``ast`` over every module): relative and absolute
imports of fttestbed modules at module level, without ``if TYPE_CHECKING:`` blocks (type
hints only) and without imports inside functions. Importing ``a.b.c`` from outside package
``a.b`` also runs ``a/b/__init__.py``, so such an import is an edge to the package too.

The layering (lowest first; the same list is in the fttestbed/__init__.py docstring): a
module may import modules of its own layer or below, never above.
"""

from __future__ import annotations

import ast
from pathlib import Path

import fttestbed

ROOT = Path(fttestbed.__file__).resolve().parent

#: Layers, lowest first: the ground floor, then each subpackage (see fttestbed/__init__.py).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("version", "errors", "digest", "io", "resources"),
    ("kinematics",),
    ("collision",),
    ("planning",),
    ("scenario",),
    ("sim",),
    ("env",),
    ("experiments",),
    ("viz",),
    ("cli",),
    ("__main__",),
)

#: Function-level fttestbed imports still to be hoisted in modules other engineers own (the
#: lead empties this set); every other module imports fttestbed modules at module level only.
FUNCTION_IMPORTS_TODO = {
    "fttestbed.env.environment",
}


def _modules() -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package __init__)."""
    out = {}
    for p in sorted(ROOT.rglob("*.py")):
        parts = ["fttestbed", *p.relative_to(ROOT).with_suffix("").parts]
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return out


MODULES = _modules()


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _module_level_imports(body: list[ast.stmt]):
    """Import statements run when the module is imported (not TYPE_CHECKING, not in a def)."""
    for n in body:
        if isinstance(n, (ast.Import, ast.ImportFrom)):
            yield n
        elif isinstance(n, ast.If):
            if not _is_type_checking(n.test):
                yield from _module_level_imports(n.body)
            yield from _module_level_imports(n.orelse)
        elif isinstance(n, ast.Try):
            for block in (n.body, *(h.body for h in n.handlers), n.orelse, n.finalbody):
                yield from _module_level_imports(block)
        elif isinstance(n, (ast.With, ast.For, ast.While)):
            yield from _module_level_imports(n.body)


def _targets(name: str, is_pkg: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The fttestbed modules an import statement of module ``name`` loads."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "fttestbed"]
    if node.level:
        base = name.split(".") if is_pkg else name.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        mod = ".".join(base + ([node.module] if node.module else []))
    else:
        mod = node.module or ""
    if mod.split(".")[0] != "fttestbed":
        return []
    return [f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod for a in node.names]


def import_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, (path, is_pkg) in MODULES.items():
        edges: set[str] = set()
        for node in _module_level_imports(ast.parse(path.read_text()).body):
            for t in _targets(name, is_pkg, node):
                if t not in MODULES:
                    continue
                edges.add(t)
                parts = t.split(".")
                for k in range(2, len(parts)):  # parent packages below the root run first
                    pkg = ".".join(parts[:k])
                    if not (name == pkg or name.startswith(pkg + ".")):
                        edges.add(pkg)
        edges.discard(name)
        graph[name] = edges
    return graph


def _layer(name: str) -> int:
    """Layer index of a module; the root package (which re-exports everything) is the top."""
    parts = name.split(".")
    if len(parts) == 1:
        return len(LAYERS)
    for k, layer in enumerate(LAYERS):
        if parts[1] in layer:
            return k
    raise AssertionError(f"{name}: not in LAYERS; add its package to the layering")


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle (as a path a -> ... -> a), or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return stack[stack.index(w):] + [w]
            if w not in state:
                found = visit(w)
                if found:
                    return found
        stack.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state:
            found = visit(v)
            if found:
                return found
    return None


def test_graph_sees_relative_absolute_and_package_imports():
    g = import_graph()
    # relative (from ..errors import ...), and the package a submodule import runs
    assert "fttestbed.errors" in g["fttestbed.planning.plan_record"]
    assert "fttestbed.planning" in g["fttestbed.sim.trial"]
    # TYPE_CHECKING-only imports are no edges
    assert not any(t.startswith("fttestbed.scenario") for t in g["fttestbed.planning.binding"])
    assert len(g) == len(MODULES) > 60


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycles():
    cycle = _cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_no_imports_upward():
    upward = sorted(f"{m} imports {t}" for m, ts in import_graph().items() for t in ts if _layer(t) > _layer(m))
    assert not upward, "imports above the module's layer:\n" + "\n".join(upward)


def test_layering_is_documented_in_the_package_docstring():
    doc = fttestbed.__doc__ or ""
    for layer in LAYERS[1:-1]:
        assert f"fttestbed.{layer[0]}" in doc, layer
    order = [doc.index(f"fttestbed.{layer[0]}`") for layer in LAYERS[1:-1]]
    assert order == sorted(order), "the docstring lists the layers in another order"


def test_function_level_imports_only_for_optional_dependencies():
    """fttestbed modules are imported at module level (a hidden import hides a cycle)."""
    found = []
    for name, (path, _) in MODULES.items():
        if name in FUNCTION_IMPORTS_TODO:
            continue
        for f in ast.walk(ast.parse(path.read_text())):
            if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for n in ast.walk(f):
                    if isinstance(n, ast.ImportFrom) and (n.level or (n.module or "").startswith("fttestbed")):
                        found.append(f"{path.relative_to(ROOT.parent)}:{n.lineno}")
    assert not found, "fttestbed imports inside functions:\n" + "\n".join(found)
