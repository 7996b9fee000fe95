"""The package's shape: the top level holds the packages, ``cli.py`` and ``io.py``;
no module imports one that imports it back; no file imports another's private
(underscore) names or uses an underscore attribute that only another file defines.
Read from the source with :mod:`ast`, nothing is imported."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "rruav_bench"
TOP_LEVEL = {"__init__.py", "cli.py", "io.py", "algos", "envs", "plots", "sim", "suite"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imported_modules(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules ``name`` imports anywhere in its file (lazy imports too);
    ``from . import x`` counts as importing ``x``, not the package around it."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            submodules = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
            targets = submodules if node.module is None and submodules else [target, *submodules]
        else:
            continue
        # a module's own package (``from rruav_bench import __version__``) is not a cycle
        found |= {t for t in targets if t in known and t != name and not name.startswith(t + ".")}
    return found


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_the_top_level_holds_the_packages_cli_and_io():
    entries = {p.name for p in PACKAGE.iterdir() if p.name != "__pycache__"}
    assert entries == TOP_LEVEL


def test_no_module_imports_a_module_that_imports_it():
    modules = package_modules()
    graph = {n: imported_modules(n, p, set(modules)) for n, p in modules.items()}
    assert import_cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_cycles(graph) == [["a", "b", "c"]]


@pytest.mark.parametrize("folder", ["rruav_bench", "tests", "bench"])
def test_no_file_imports_a_private_name_of_another(folder):
    private = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                private += [
                    f"{path.relative_to(ROOT)}:{node.lineno} {a.name}"
                    for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")
                ]
    assert private == []


#: underscore attributes that are other libraries' and read where ours cannot help it
FOREIGN_PRIVATE = {"_episode_num": "Stable-Baselines3's episode counter (OffPolicyAlgorithm)"}


def defined_names(tree: ast.AST) -> set[str]:
    """Names a file defines: functions, classes, and the targets of its assignments
    (attributes and names, inside tuples too)."""
    out: set[str] = set()

    def targets(node: ast.AST) -> None:
        if isinstance(node, ast.Attribute):
            out.add(node.attr)
        elif isinstance(node, ast.Name):
            out.add(node.id)
        elif isinstance(node, (ast.Tuple, ast.List)):
            for elt in node.elts:
                targets(elt)

    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                targets(target)
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets(node.target)
    return out


def test_no_file_uses_a_private_attribute_defined_in_another():
    files = sorted(p for folder in ("rruav_bench", "tests", "bench") for p in (ROOT / folder).rglob("*.py"))
    trees = {p: ast.parse(p.read_text()) for p in files}
    defined = {p: defined_names(t) for p, t in trees.items()}
    ours = set().union(*defined.values())
    used = []
    for path, tree in trees.items():
        for node in ast.walk(tree):
            name = node.attr if isinstance(node, ast.Attribute) else ""
            if (name.startswith("_") and not name.startswith("__") and name in ours
                    and name not in defined[path] and name not in FOREIGN_PRIVATE):
                used.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}")
    assert used == []


def test_defined_names_reads_assignments_and_not_reads():
    tree = ast.parse("x._hidden = 1\ny = (a._p, b._q)\n")
    assert {"_hidden", "_p", "_q"} - defined_names(tree) == {"_p", "_q"}
