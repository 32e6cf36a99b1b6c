"""The shape of the code (ARCHITECTURE.md): modules of one idea (at most 400 lines, functions at
most 80), packages that name their public API, no module that imports another's private name, no
import circle inside a package, and the tracking methods apart from each other."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from graph_helpers import ROOT

SRC = ROOT / "src"
MODULES = sorted(p for p in SRC.rglob("*.py") if "/build/" not in str(p) and p.name != "setup.py")
MAX_MODULE_LINES, MAX_FUNCTION_LINES = 400, 80


def _module_name(path: Path) -> str | None:
    """voxpose_x.a.b for src/voxpose_x/voxpose_x/a/b.py (None for tests and launch files)."""
    rel = path.relative_to(SRC).parts
    if len(rel) < 3 or rel[1] != rel[0]:
        return None
    parts = list(rel[1:])
    parts[-1] = parts[-1][:-3]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(tree: ast.AST, module: str, is_package: bool) -> list[tuple[str, list[str]]]:
    """(imported module, names) of every import, relative ones resolved."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module.split(".") if is_package else module.split(".")[:-1]
                pkg = pkg[: len(pkg) - node.level + 1]
                base = ".".join(pkg + ([base] if base else []))
            out.append((base, [a.name for a in node.names]))
    return out


def test_modules_and_functions_are_short() -> None:
    long_modules, long_functions = [], []
    for path in MODULES:
        text = path.read_text()
        if text.count("\n") > MAX_MODULE_LINES:
            long_modules.append(f"{path.relative_to(ROOT)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if n > MAX_FUNCTION_LINES:
                    long_functions.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert not long_modules, "modules over 400 lines:\n" + "\n".join(long_modules)
    assert not long_functions, "functions over 80 lines:\n" + "\n".join(long_functions)


def test_no_module_imports_another_modules_private_name() -> None:
    bad = []
    for path in MODULES:
        for mod, names in _imports(ast.parse(path.read_text()), _module_name(path) or "", path.name == "__init__.py"):
            if mod.startswith("voxpose"):
                bad += [f"{path.relative_to(ROOT)}: {mod}.{n}" for n in names if n.startswith("_")]
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", sorted(p.name for p in SRC.iterdir() if (p / p.name / "__init__.py").is_file()))
def test_every_package_names_its_public_api(package: str) -> None:
    tree = ast.parse((SRC / package / package / "__init__.py").read_text())
    names = [t.id for n in tree.body if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)]
    assert "__all__" in names, f"{package}/__init__.py has no __all__"


def _graph() -> dict[str, set[str]]:
    """Module -> the voxpose modules it imports (a package import counts as its __init__)."""
    known = {m for p in MODULES if (m := _module_name(p))}
    graph: dict[str, set[str]] = {}
    for path in MODULES:
        me = _module_name(path)
        if me is None:
            continue
        deps = set()
        for mod, names in _imports(ast.parse(path.read_text()), me, path.name == "__init__.py"):
            for cand in [f"{mod}.{n}" for n in names] + [mod]:
                if cand in known and cand != me:
                    deps.add(cand)
                    break
        graph[me] = deps
    return graph


def test_no_import_circle_inside_a_package() -> None:
    graph = _graph()
    state: dict[str, int] = {}
    circles: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if d.split(".")[0] != m.split(".")[0]:
                continue
            if state.get(d) == 1:
                circles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not circles, "import circles:\n" + "\n".join(" -> ".join(c) for c in circles)


def test_tracking_methods_do_not_import_each_other() -> None:
    """ekf/ and fit/ each import the contract, the shared head and the body, never the other
    method; only the factory (and the package's API) knows both."""
    graph = _graph()
    for me, deps in graph.items():
        for a, b in (("voxpose_tracker.ekf", "voxpose_tracker.fit"), ("voxpose_tracker.fit", "voxpose_tracker.ekf")):
            if me.startswith(a):
                assert not [d for d in deps if d.startswith(b)], f"{me} imports {b}"
