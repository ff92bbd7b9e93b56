"""The import layering (docs/INTERFACES.md): each layer imports only layers below it, nothing below
``rl/`` imports ``rl/``, ``eval/`` imports no command-line module, no module imports a private
name (``_x``) of another package, and no two modules import each other, directly or round a
longer circle (a library module stands alone; its command line imports it, never the reverse).
Imports inside functions count too (read with ``ast``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# layer of each package (a module may import its own package and lower layers only)
LAYER = {
    "hybridmimic_rl": 0,  # the top package itself (its __init__: the version only)
    "robots": 0,
    "hybridmimic_rl.math": 0,
    "hybridmimic_rl.sim": 1,
    "hybridmimic_rl.control": 1,
    "hybridmimic_rl.motion": 1,
    "hybridmimic_rl.viz": 1,
    "hybridmimic_rl.envs": 2,
    "tasks": 3,
    "hybridmimic_rl.rl": 4,
    "hybridmimic_rl.eval": 5,
}
CLI_MODULES = {
    "train", "play", "export", "hybridmimic_rl.rl.train_cli", "hybridmimic_rl.rl.play_cli",
    "hybridmimic_rl.eval.sim2sim",  # the sim2sim command line; its library is eval.sim2sim_eval
}  # fmt: skip


def package_of(module: str) -> str | None:
    for pkg in sorted(LAYER, key=len, reverse=True):
        if module == pkg or (module.startswith(pkg + ".") and pkg != "hybridmimic_rl"):
            return pkg
    return None


def modules() -> dict[str, Path]:
    out = {}
    for top in ("hybridmimic_rl", "tasks", "robots"):
        for path in (ROOT / top).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = path
    return out


def imports(module: str, path: Path) -> list[tuple[str, list[str], int]]:
    """``(imported module, imported names, line)`` of every import statement, relative ones resolved."""
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_pkg else module.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            out.append((base, [a.name for a in node.names], node.lineno))
    return out


def import_graph(mods: dict[str, Path]) -> dict[str, dict[str, int]]:
    """``{module: {imported module: first line}}`` over ``mods``: ``import a.b`` and ``from a import b``
    (``a.b`` a module) point at ``a.b``, ``from a import name`` at ``a``; modules outside ``mods``
    and a module's import of itself are left out."""
    graph: dict[str, dict[str, int]] = {}
    for module, path in mods.items():
        out: dict[str, int] = {}
        for target, names, line in imports(module, path):
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in mods]
            hits = subs + ([target] if target in mods and (not names or len(subs) < len(names)) else [])
            for hit in hits:
                if hit != module:
                    out.setdefault(hit, line)
        graph[module] = out
    return graph


def import_cycles(graph: dict[str, dict[str, int]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan): every set of modules
    that import each other, directly or round a circle."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def describe_cycle(graph: dict[str, dict[str, int]], cycle: frozenset[str]) -> str:
    """The import statements inside one cycle, ``a:line -> b``."""
    edges = [(a, b, line) for a in sorted(cycle) for b, line in graph[a].items() if b in cycle]
    return "; ".join(f"{a}:{line} -> {b}" for a, b, line in edges)


MODULES = modules()


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_respects_the_layering(module):
    path, own = MODULES[module], package_of(module)
    assert own is not None, f"{module}: not in a known layer"
    for target, names, line in imports(module, path):
        where = f"{path.relative_to(ROOT)}:{line} imports {target}"
        dep = package_of(target)
        if dep is not None and dep != own:
            assert LAYER[dep] <= LAYER[own], f"{where}: layer {dep} is above {own}"
            assert not any(n.startswith("_") for n in names), f"{where}: a private name {names}"
        if own == "hybridmimic_rl.eval":
            assert target not in CLI_MODULES, f"{where}: eval/ must not import a command-line module"


def test_no_two_modules_import_each_other():
    """No import circle of any length, imports inside functions included (each library module
    stands alone; its command line imports it, never the reverse)."""
    graph = import_graph(MODULES)
    cycles = import_cycles(graph)
    assert not cycles, "import circles: " + " | ".join(describe_cycle(graph, c) for c in cycles)


def test_the_cycle_check_sees_a_circle(tmp_path):
    """A three-module circle (one import inside a function, one relative) and a pair are found, a
    chain is not; a package importing its submodule is an edge to that submodule."""
    pkg = tmp_path / "p"
    pkg.mkdir()
    files = {
        "__init__.py": "from . import a\n",
        "a.py": "import p.b\n",
        "b.py": "def f():\n    from .c import x\n",
        "c.py": "from p import a\n",
        "d.py": "from p.e import y\n",
        "e.py": "from p import d\n",
        "f.py": "import p.a\n",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    mods = {("p" if n == "__init__.py" else f"p.{n[:-3]}"): pkg / n for n in files}
    graph = import_graph(mods)
    assert graph["p"] == {"p.a": 1} and graph["p.b"] == {"p.c": 2}
    assert sorted(sorted(c) for c in import_cycles(graph)) == [["p.a", "p.b", "p.c"], ["p.d", "p.e"]]
    assert "p.b:2 -> p.c" in describe_cycle(graph, frozenset({"p.a", "p.b", "p.c"}))


def test_the_checks_see_a_violation(tmp_path):
    """The reader resolves relative imports and finds imports inside functions."""
    f = tmp_path / "mod.py"
    f.write_text("def g():\n    from ..rl.train_cli import _x\n")
    assert imports("hybridmimic_rl.envs.mod", f) == [("hybridmimic_rl.rl.train_cli", ["_x"], 2)]
