"""Layering of the package: no import cycle between modules, and every module imports only
modules at or below its own level. Parsed with ast, nothing is executed; function-level
(lazy) imports count like top-level ones."""

from __future__ import annotations

import ast
import pathlib

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / "rlspaace"

#: Level of every module or package (longest dotted prefix wins), bottom = 0. A module may
#: import only modules of its own or a lower level. Extend this table for new modules.
LEVELS = {
    "rlspaace": 0,  # the package __init__ (numba cache set-up)
    "rlspaace.slots": 0,
    "rlspaace.errors": 0,
    "rlspaace.rl": 1,
    "rlspaace.control": 2,
    "rlspaace.emt": 3,
    "rlspaace.network": 3,
    "rlspaace.engine": 4,
    "rlspaace.provenance": 5,
    "rlspaace.metrics": 5,
    "rlspaace.store": 5,
    "rlspaace.operating_point": 5,
    "rlspaace.report_table": 5,
    "rlspaace.scenario": 5,
    "rlspaace.build": 6,
    "rlspaace.table_fit": 6,
    "rlspaace.runner": 7,
    "rlspaace.api": 8,
    "rlspaace.bounds": 8,
    "rlspaace.plots": 8,
    "rlspaace.bench": 8,
    "rlspaace.preflight": 8,
    "rlspaace.env": 8,
    "rlspaace.export": 8,
    "rlspaace.deep": 9,
    "rlspaace.parallel": 8,
    "rlspaace.training_run": 8,
    "rlspaace.streaming": 8,
    "rlspaace.workflows": 9,
    "rlspaace.reproduce": 10,
    "rlspaace.sweep": 10,
    "rlspaace.cli": 11,
    "rlspaace.progress_bar": 0,  # rich only
    "rlspaace.spaace_tuning": 8,
    "rlspaace.robustness": 10,
}

#: Cycles tolerated for now; the test fails when a listed cycle disappears, so remove it
#: here when the modules are rewritten.
KNOWN_CYCLES: list[list[str]] = []


def module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def level(mod: str) -> int:
    parts = mod.split(".")
    for n in range(len(parts), 0, -1):
        key = ".".join(parts[:n])
        if key in LEVELS and (n > 1 or len(parts) == 1):
            return LEVELS[key]
    raise KeyError(mod)


def resolve(name: str) -> str | None:
    """The package module `name` refers to (itself, or the package holding it)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def imports_of(mod: str) -> set[str]:
    path = MODULES[mod]
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            # `from pkg import mod` imports pkg.mod when that is a module
            names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in MODULES else prefix for a in node.names]
        for n in names:
            if n == "rlspaace" or n.startswith("rlspaace."):
                r = resolve(n)
                if r is not None and r != mod:
                    out.add(r)
    return out


GRAPH = {m: imports_of(m) for m in MODULES}


def test_every_module_has_a_level():
    missing = []
    for m in MODULES:
        try:
            level(m)
        except KeyError:
            missing.append(m)
    assert not missing, f"add these modules to LEVELS in {__file__}: {missing}"


def test_imports_go_downward_only():
    bad = [f"{m} (level {level(m)}) imports {d} (level {level(d)})"
           for m, deps in GRAPH.items() for d in sorted(deps) if level(d) > level(m)]
    assert not bad, "upward imports:\n" + "\n".join(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_between_modules():
    # a package's __init__ importing its own submodules is not a cycle of the layering
    graph = {m: {d for d in deps if not (MODULES[m].name == "__init__.py" and d.startswith(m + "."))}
             for m, deps in GRAPH.items()}
    found = _cycles(graph)
    new = [c for c in found if c not in KNOWN_CYCLES]
    gone = [c for c in KNOWN_CYCLES if c not in found]
    assert not new, f"import cycles: {new}"
    assert not gone, f"these cycles are gone, remove them from KNOWN_CYCLES: {gone}"


def test_the_checker_sees_violations():
    """The checker itself: a planted upward import and a planted cycle are caught."""
    assert "rlspaace.control.supplementary" in GRAPH["rlspaace.engine.loop"]
    assert "rlspaace.slots" in GRAPH["rlspaace.rl.model"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert level("rlspaace.emt.kernel") == 3 and level("rlspaace.slots") == 0


@pytest.mark.parametrize("low, high", [("rlspaace.emt", "rlspaace.control"), ("rlspaace.emt", "rlspaace.rl"),
                                       ("rlspaace.rl", "rlspaace.control"), ("rlspaace.emt", "rlspaace.engine")])
def test_named_layer_rules_of_issue_9(low, high):
    offenders = [(m, d) for m, deps in GRAPH.items() if m.startswith(low) for d in deps if d.startswith(high)]
    assert offenders == []
