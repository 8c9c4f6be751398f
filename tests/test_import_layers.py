"""The packages import in one direction only and no module imports itself back (ast over every module).

Layers, lowest first: ``coverage_envs`` < ``planners`` < ``baselines`` < ``train`` < the CLI
(``coverage_envs.cli*`` modules, which sit on top of everything although they live in
``coverage_envs``). Inside ``planners`` the sub-packages are layered too: the shared
``padded_grid`` and the compiled ``kernels`` < ``paper`` < ``walks`` < ``division`` < the
pipeline modules at the top level.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("coverage_envs", "planners", "baselines", "train")
LAYERS = {"coverage_envs": 0, "planners": 1, "baselines": 2, "train": 3, "cli": 4}
PLANNER_LAYERS = {"padded_grid": 0, "kernels": 0, "paper": 1, "walks": 2, "division": 3}
#: Upward imports allowed, each ``(importer, imported)``: none. The test fails on any upward
#: import and on an entry here that is gone.
KNOWN_UPWARD: frozenset[tuple[str, str]] = frozenset()
#: Import cycles allowed, each as the sorted tuple of its modules: none; same rules as
#: :data:`KNOWN_UPWARD`.
KNOWN_CYCLES: frozenset[tuple[str, ...]] = frozenset()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The project modules ``name`` imports anywhere in its body (function-level imports too)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [base] + [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    top, _, rest = module.partition(".")
    if (top == "coverage_envs" and rest.split(".")[0].startswith("cli")) or module == "coverage_envs.__main__":
        return LAYERS["cli"]
    return LAYERS[top]


def _planner_layer(module: str) -> int:
    parts = module.split(".")
    return PLANNER_LAYERS.get(parts[1], len(PLANNER_LAYERS)) if len(parts) > 1 else len(PLANNER_LAYERS) + 1


def test_the_walk_finds_the_modules_and_their_imports() -> None:
    assert "planners.pipeline" in MODULES and "coverage_envs.grid_map" in MODULES
    assert "planners.paper.darp" in GRAPH["planners.pipeline"]


def test_no_upward_imports_between_packages() -> None:
    upward = {(a, b) for a, targets in GRAPH.items() for b in targets if _layer(b) > _layer(a)}
    assert upward - KNOWN_UPWARD == set(), "upward imports (lower layer importing a higher one)"
    assert KNOWN_UPWARD - upward == set(), "listed as known but gone: remove from KNOWN_UPWARD"


def test_planner_sub_packages_import_downward_only() -> None:
    upward = {
        (a, b)
        for a, targets in GRAPH.items()
        if a.startswith("planners.")
        for b in targets
        if b.startswith("planners") and _planner_layer(b) > _planner_layer(a)
    }
    assert upward == set()


def _cycles() -> set[tuple[str, ...]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: set[tuple[str, ...]] = set()

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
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
            if len(component) > 1:
                found.add(tuple(sorted(component)))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles() -> None:
    cycles = _cycles()
    assert cycles - KNOWN_CYCLES == set(), "import cycles"
    assert KNOWN_CYCLES - cycles == set(), "listed as known but gone: remove from KNOWN_CYCLES"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith("planners")))
def test_planner_functions_are_short(name: str) -> None:
    """No function body in ``planners`` (docstring aside) is over 80 lines."""
    long = []
    for node in ast.walk(ast.parse(MODULES[name].read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant):
                body = body[1:]
            if body and (body[-1].end_lineno or 0) - body[0].lineno + 1 > 80:
                long.append(node.name)
    assert long == []
