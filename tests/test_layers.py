"""Layering of the package, per package: every package (a sub-package of rlspaace, or one of
the few top-level modules) has a level, and a module may import only from its own package
or from a package of a strictly LOWER level; no import cycle between packages, nor between
modules. Parsed with ast, nothing is executed; function-level (lazy) imports count like
top-level ones. The planted-violation tests run the same checker over a copy of the
package with one import added and show that it fails."""

from __future__ import annotations

import ast
import pathlib
import re
import shutil

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / "rlspaace"

#: Level of every package (bottom = 0). A module may import from its own package or from a
#: package of a strictly lower level; two packages on one level may not import each other.
#: A new package gets a row here; a new module inside a package needs nothing.
LEVELS = {
    "rlspaace.errors": 0,  # the exception types shown to the user
    "rlspaace.slots": 0,  # the slot layout shared by engine, controllers and RL
    "rlspaace.runtime": 0,  # the version and the numba cache set-up
    "rlspaace.rl": 1,  # discretisation, model statistics, planning, trainer
    "rlspaace.control": 2,  # baseline, SPAACE, RL-SPAACE decide
    "rlspaace.network": 3,  # pure data: test systems and the registry
    "rlspaace.emt": 4,  # numba physics: elements, assembly, solve, inverter model, steady state
    "rlspaace.engine": 5,  # the closed loop, Simulation
    "rlspaace.analysis": 5,  # metrics of a trace (and their units, which the store writes), operating point
    "rlspaace.scenario": 6,  # schema, event vocabulary, loading, migration
    "rlspaace.store": 6,  # all HDF5, provenance
    "rlspaace.sim": 7,  # scenario -> plant, runner, table fit, library functions
    "rlspaace.env": 8,  # Gymnasium environment
    "rlspaace.export": 8,  # COMTRADE and policy export
    "rlspaace.report": 8,  # tables, figures
    "rlspaace.workflows": 9,  # train, evaluate, simulate, tune, preflight, streaming, Dask, deep
    "rlspaace.studies": 10,  # seeds, sweep, reproduce, bench, bounds
    "rlspaace.cli": 11,  # typer: parse, call, print
    "rlspaace.api": 11,  # the public API
    "rlspaace": 12,  # the package __init__: the public API's names
}

#: Cycles tolerated for now (none); the test fails when a listed cycle disappears.
KNOWN_CYCLES: list[list[str]] = []


def module_name(root: pathlib.Path, path: pathlib.Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_of(mod: str) -> str:
    """The package a module belongs to: rlspaace.<first part>, or rlspaace for the __init__."""
    return ".".join(mod.split(".")[:2])


def import_graph(root: pathlib.Path) -> dict[str, set[str]]:
    """Module -> the package modules it imports (the module itself, or the package holding
    the imported name)."""
    modules = {module_name(root, p): p for p in sorted(root.rglob("*.py"))}

    def resolve(name: str) -> str | None:
        while name:
            if name in modules:
                return name
            name = name.rpartition(".")[0]
        return None

    graph = {}
    for mod, path in modules.items():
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
                names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in modules else prefix for a in node.names]
            for n in names:
                if n == "rlspaace" or n.startswith("rlspaace."):
                    r = resolve(n)
                    if r is not None and r != mod:
                        out.add(r)
        graph[mod] = out
    return graph


def unleveled(graph: dict[str, set[str]], levels: dict[str, int]) -> list[str]:
    return sorted({package_of(m) for m in graph if package_of(m) not in levels})


def upward_imports(graph: dict[str, set[str]], levels: dict[str, int]) -> list[str]:
    """Imports from another package that is not strictly lower."""
    bad = []
    for m, deps in graph.items():
        pm = package_of(m)
        for d in sorted(deps):
            pd = package_of(d)
            if pd != pm and levels[pd] >= levels[pm]:
                bad.append(f"{m} ({pm}, level {levels[pm]}) imports {d} ({pd}, level {levels[pd]})")
    return bad


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for m, deps in graph.items():
        out.setdefault(package_of(m), set()).update(package_of(d) for d in deps if package_of(d) != package_of(m))
    return out


def module_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """`graph` without a package __init__'s imports of its own submodules (re-exports)."""
    return {m: {d for d in deps if not d.startswith(m + ".")} for m, deps in graph.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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
    return sorted(out)


def violations(root: pathlib.Path, levels: dict[str, int] = LEVELS) -> list[str]:
    """Everything the layer rules forbid in the package at `root`, one line each."""
    graph = import_graph(root)
    missing = unleveled(graph, levels)
    if missing:
        return [f"package without a level in LEVELS: {p}" for p in missing]
    out = [f"upward: {b}" for b in upward_imports(graph, levels)]
    out += [f"package cycle: {c}" for c in cycles(package_graph(graph)) if c not in KNOWN_CYCLES]
    out += [f"module cycle: {c}" for c in cycles(module_graph(graph)) if c not in KNOWN_CYCLES]
    return out


GRAPH = import_graph(PKG)


def test_every_package_has_a_level():
    assert unleveled(GRAPH, LEVELS) == [], f"add these packages to LEVELS in {__file__}"


def test_imports_go_downward_only():
    bad = upward_imports(GRAPH, LEVELS)
    assert not bad, "imports not strictly downward:\n" + "\n".join(bad)


def test_no_package_cycle():
    assert cycles(package_graph(GRAPH)) == []


def test_no_import_cycle_between_modules():
    found = cycles(module_graph(GRAPH))
    assert [c for c in found if c not in KNOWN_CYCLES] == [], f"import cycles: {found}"
    assert [c for c in KNOWN_CYCLES if c not in found] == [], "gone: remove them from KNOWN_CYCLES"


def test_the_package_passes_the_checker():
    assert violations(PKG) == []


def test_at_most_six_top_level_modules():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert len(top) <= 6, top


def _planted(tmp_path: pathlib.Path, edits: dict[str, str]) -> pathlib.Path:
    """A copy of the package with `line` appended to each file of `edits`."""
    root = tmp_path / "rlspaace"
    shutil.copytree(PKG, root, ignore=shutil.ignore_patterns("__pycache__"))
    for rel, line in edits.items():
        p = root / rel
        p.write_text(p.read_text() + f"\n\ndef _planted():\n    {line}\n")
    return root


def test_a_planted_upward_import_fails(tmp_path):
    # the RL core importing the engine (a lazy, function-level import, as the worst case)
    root = _planted(tmp_path, {"rl/model.py": "from rlspaace.engine.loop import run"})
    found = violations(root)
    assert any(
        v.startswith("upward: rlspaace.rl.model (rlspaace.rl, level 1) imports rlspaace.engine.loop") for v in found
    ), found


def test_a_planted_same_level_import_fails(tmp_path):
    # two packages on one level may not import each other: one of them must sit lower
    root = _planted(tmp_path, {"store/h5.py": "from rlspaace.scenario import schema"})
    assert any(
        v.startswith("upward: rlspaace.store.h5 (rlspaace.store, level 6) imports rlspaace.scenario")
        for v in violations(root)
    )


def test_a_planted_package_cycle_fails(tmp_path):
    # network imports emt (whose assembly reads network data): the old emt <-> network cycle
    root = _planted(tmp_path, {"network/data.py": "from rlspaace.emt import elements"})
    found = violations(root)
    assert "package cycle: ['rlspaace.emt', 'rlspaace.network']" in found, found
    # the cycle checker sees it with the levels out of the way too (both on one level)
    flat = {**LEVELS, "rlspaace.emt": 3}
    assert "package cycle: ['rlspaace.emt', 'rlspaace.network']" in violations(root, flat)


def test_a_planted_module_cycle_fails(tmp_path):
    root = _planted(
        tmp_path,
        {"rl/discretise.py": "from rlspaace.rl import trainer", "rl/trainer.py": "from rlspaace.rl import discretise"},
    )
    assert "module cycle: ['rlspaace.rl.discretise', 'rlspaace.rl.trainer']" in violations(root)


def test_a_package_without_a_level_fails(tmp_path):
    root = _planted(tmp_path, {})
    (root / "newlayer").mkdir()
    (root / "newlayer" / "__init__.py").write_text("")
    assert violations(root) == ["package without a level in LEVELS: rlspaace.newlayer"]


def test_the_checker_reads_what_is_there():
    assert "rlspaace.control.supplementary" in GRAPH["rlspaace.engine.loop"]
    assert "rlspaace.slots" in GRAPH["rlspaace.rl.model"]
    assert "rlspaace.network.data" in GRAPH["rlspaace.emt.assemble"]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize(
    "low, high",
    [
        ("rlspaace.emt", "rlspaace.control"),
        ("rlspaace.emt", "rlspaace.rl"),
        ("rlspaace.rl", "rlspaace.control"),
        ("rlspaace.emt", "rlspaace.engine"),
        ("rlspaace.network", "rlspaace.emt"),
    ],
)
def test_named_layer_rules(low, high):
    offenders = [(m, d) for m, deps in GRAPH.items() if m.startswith(low) for d in deps if d.startswith(high)]
    assert offenders == []


def test_the_readme_layout_matches_the_tree():
    """Every package and top-level module has its line in the README's layout section, every
    module of a package is named in its package's entry, and every file that section names
    exists where it says."""
    text = (PKG.parent / "README.md").read_text()
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    entries: dict[str, str] = {}
    for line in section.splitlines():
        head = line[4:].split(" ", 1)[0] if line.startswith("    rlspaace/") else ""
        if head:
            entries[head] = line
        elif entries and line.startswith("     "):
            entries[list(entries)[-1]] += line
    tree = {f"rlspaace/{p.name}/" for p in PKG.iterdir() if (p / "__init__.py").exists()}
    tree |= {f"rlspaace/{p.name}" for p in PKG.glob("*.py")}
    assert set(entries) == tree
    for head, body in entries.items():
        if head.endswith("/"):
            named = set(re.findall(r"\b(\w+\.py)\b", body))
            for name in named:
                assert (PKG.parent / head / name).exists(), f"README layout: {head}{name} does not exist"
            modules = {p.name for p in (PKG.parent / head).glob("*.py")} - {"__init__.py"}
            assert modules <= named, f"README layout: {head} does not name {sorted(modules - named)}"


def test_modules_find_the_checkout_from_their_folder():
    """Paths from a module's own file to the checkout (scenarios/, bench/) survive the move
    into the layer folders (a regression of the house layout: they pointed into rlspaace/)."""
    from rlspaace.store import provenance
    from rlspaace.studies import bench

    assert bench.bench_scenario_path("case1.yaml").is_file()
    assert (PKG.parent / "bench" / "dpsim_single_inverter.py").is_file()
    text = (PKG / "studies" / "bench.py").read_text()
    assert text.count("parents[2]") == 3 and "parent.parent" not in text
    assert "parents[2]" in (PKG / "store" / "provenance.py").read_text()
    assert provenance._git_commit() != "unknown" or not (PKG.parent / ".git").exists()


def private_imports(root: pathlib.Path) -> list[str]:
    """`from pkg.mod import _name` across packages: a private name used outside its package."""
    out = []
    for path in sorted(root.rglob("*.py")):
        mod = module_name(root, path)
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").startswith("rlspaace"):
                if package_of(node.module) == package_of(mod):
                    continue
                out += [
                    f"{mod} imports {node.module}.{a.name}"
                    for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")
                ]
    return out


def test_no_private_name_is_imported_across_packages(tmp_path):
    assert private_imports(PKG) == []
    root = _planted(tmp_path, {"studies/seeds.py": "from rlspaace.workflows import _deep_traces"})
    assert private_imports(root) == ["rlspaace.studies.seeds imports rlspaace.workflows._deep_traces"]


def test_the_files_docs_and_comments_point_to_exist():
    """Every rlspaace/....py path named in the README, docs/ and the package's own text
    exists, and DESIGN.md is named where it is (beside the repository, ../shared/)."""
    root = PKG.parent
    texts = [root / "README.md", *sorted((root / "docs").glob("*.md")), *sorted(PKG.rglob("*.py"))]
    missing, design = [], []
    for path in texts:
        text = path.read_text()
        missing += [
            f"{path.relative_to(root)}: {m}"
            for m in sorted(set(re.findall(r"\brlspaace/[\w/]+\.py\b", text)))
            if not (root / m).exists()
        ]
        design += [f"{path.relative_to(root)}" for m in re.finditer(r"(?<![\w/.])DESIGN\.md", text)]
    assert missing == [] and design == [], (missing, design)
