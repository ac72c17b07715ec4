"""The house rules, enforced: layers, no cycles, room sizes, text that reads on its own.

The import graph is read from the source with ``ast`` (every ``import`` statement,
including those inside functions and ``TYPE_CHECKING`` blocks), so a lazy import cannot
hide an upward dependency or a cycle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "workbench"

#: The layer of each module, by the first part of its dotted name under ``workbench``.
BASE = {"_version", "errors", "validation", "signals", "loop", "progress", "parallel", "fault_kinds", "resources",
        "expressions"}
LAYER_OF = {**{name: "base" for name in BASE}, "physics": "physics", "io": "io", "sim": "sim", "model": "model",
            "estimation": "estimation", "control": "control", "diagnosis": "diagnosis", "datasets": "datasets",
            "experiments": "experiments", "cli": "cli", "__main__": "cli", "__init__": "api"}
#: What each layer may import (besides itself). The agents (model, estimation, control,
#: diagnosis) never import the simulated world (sim), and control and diagnosis are beside
#: each other.
ALLOWED = {
    "base": set(),
    "physics": {"base"},
    "io": {"base", "physics"},
    "sim": {"base", "physics"},
    "model": {"base", "physics", "io"},
    "estimation": {"base", "physics", "io", "model"},
    "control": {"base", "physics", "io", "model", "estimation"},
    "diagnosis": {"base", "physics", "io", "model", "estimation"},
    "datasets": {"base", "physics", "io", "sim", "model", "estimation", "control", "diagnosis"},
    "experiments": {"base", "physics", "io", "sim", "model", "estimation", "control", "diagnosis", "datasets"},
    "cli": {"base", "physics", "io", "sim", "model", "estimation", "control", "diagnosis", "datasets",
            "experiments", "api"},
    "api": {"base", "physics", "io", "sim", "model", "estimation", "control", "diagnosis", "datasets",
            "experiments"},
}
AGENTS = {"model", "estimation", "control", "diagnosis"}


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def layer(module: str) -> str:
    parts = module.split(".")
    return "api" if len(parts) == 1 else LAYER_OF[parts[1]]


def imports_of(path: Path, modules: set[str], root: Path = PACKAGE) -> set[str]:
    """The workbench modules ``path`` imports anywhere in its code (``from pkg import mod``
    imports the module ``pkg.mod``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = module_name(path, root)
    package = here if path.name == "__init__.py" else here.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names]
        for name in names:
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name and name != here and name.startswith("workbench"):
                found.add(name)
    return found


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    files = sorted(package.rglob("*.py"))
    modules = {module_name(f, package) for f in files}
    return {module_name(f, package): imports_of(f, modules, package) for f in files}


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Each import that runs against the layers, with the rule it breaks."""
    out = []
    for module, deps in sorted(graph.items()):
        for dep in sorted(deps):
            a, b = layer(module), layer(dep)
            if a == b:
                continue
            if b == "sim" and a in AGENTS:
                out.append(f"{module} -> {dep}: an agent imports the simulated world")
            elif b not in ALLOWED[a]:
                out.append(f"{module} -> {dep}: layer {a} may not import layer {b}")
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles (strongly connected components of more than one module)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_every_module_has_a_layer():
    for module in import_graph():
        layer(module)  # a KeyError names a module outside the layer table


def test_imports_follow_the_layers():
    assert violations(import_graph()) == []


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_the_checks_catch_a_wrong_import(tmp_path):
    """A deliberately wrong tree: an agent importing the world (inside a function), and a cycle."""
    root = tmp_path / "workbench"
    for sub in ("sim", "diagnosis"):
        (root / sub).mkdir(parents=True)
        (root / sub / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "sim" / "runner.py").write_text("from workbench.sim import field\n")
    (root / "sim" / "field.py").write_text("def f():\n    from workbench.sim.runner import run\n")
    (root / "diagnosis" / "model.py").write_text("def g():\n    import workbench.sim.field\n")
    graph = import_graph(root)
    assert violations(graph) == ["workbench.diagnosis.model -> workbench.sim.field: an agent imports the simulated world"]
    assert cycles(graph) == [["workbench.sim.field", "workbench.sim.runner"]]


def _files():
    return sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", _files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_rooms_are_small(path):
    """No file over 400 lines, no function over 80."""
    text = path.read_text()
    assert len(text.splitlines()) <= 400
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            assert length <= 80, f"{node.name} has {length} lines"


@pytest.mark.parametrize("path", sorted(p for p in PACKAGE.rglob("*") if p.suffix in (".py", ".toml", ".md")),
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_text_reads_on_its_own(path):
    """No tracker issue numbers, no design file outside the repository, no ``../shared`` paths."""
    text = path.read_text()
    assert not re.search(r"issue [0-9]|DESIGN\.md|\.\./shared", text)


@pytest.mark.parametrize("path", [p for p in _files() if p.name != "__main__.py"],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_module_declares_its_public_surface(path):
    tree = ast.parse(path.read_text())
    names = {t.id for node in tree.body if isinstance(node, ast.Assign) for t in node.targets
             if isinstance(t, ast.Name)}
    names |= {node.target.id for node in tree.body if isinstance(node, ast.AnnAssign)
              and isinstance(node.target, ast.Name)}
    public = [node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))
              and not node.name.startswith("_")]
    if public or path.name == "__init__.py" and path.parent != PACKAGE / "resources":
        assert "__all__" in names, f"{path.name} defines {public[:3]}... but no __all__"
